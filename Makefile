# rrr_sym: derive robot models, test, benchmark.
PYTHON ?= python
ROBOTS := $(sort $(wildcard derive/robots/*.toml))
## where `make derive` writes (benchmarks/bench_scale.py times it into a temporary folder)
OUT ?= generated

.PHONY: derive check-generated test bench pdf clean

## regenerate generated/<name>/ for every robot in derive/robots/
derive:
	$(PYTHON) -m derive $(ROBOTS) --out $(OUT)

## fail if generated/ differs from a fresh derivation
check-generated:
	@tmp=$$(mktemp -d); \
	$(PYTHON) -m derive $(ROBOTS) --out $$tmp --quiet && \
	diff -r generated $$tmp && echo "generated/ is fresh"; \
	status=$$?; rm -rf $$tmp; exit $$status

test:
	$(PYTHON) -m pytest -q

## build/pdf/<name>/equations.pdf and equations_numeric.pdf for every generated model (one pdflatex pass each)
pdf:
	@for tex in generated/*/equations.tex generated/*/equations_numeric.tex; do \
		name=$$(basename $$(dirname $$tex)); stem=$$(basename $$tex .tex); mkdir -p build/pdf/$$name; \
		pdflatex -interaction=nonstopmode -halt-on-error -output-directory build/pdf/$$name $$tex \
			> build/pdf/$$name/$$stem.log.txt 2>&1 || { cat build/pdf/$$name/$$stem.log.txt; exit 1; }; \
		echo "build/pdf/$$name/$$stem.pdf"; \
	done

bench:
	$(PYTHON) benchmarks/bench_derive.py
	$(PYTHON) benchmarks/bench_dynamics.py
	$(PYTHON) benchmarks/bench_simulate.py
	$(PYTHON) benchmarks/bench_tune.py
	$(PYTHON) benchmarks/bench_schedule.py
	$(PYTHON) benchmarks/bench_plan.py
	$(PYTHON) benchmarks/bench_plan_hold.py
	$(PYTHON) benchmarks/bench_scale.py
	$(PYTHON) benchmarks/bench_equations.py
	$(PYTHON) benchmarks/bench_regressor.py
	$(PYTHON) benchmarks/bench_identify.py
	$(PYTHON) benchmarks/bench_adaptive.py
	$(PYTHON) benchmarks/bench_path_timing.py
	$(PYTHON) benchmarks/bench_sweep.py

clean:
	rm -rf out build dist src/*.egg-info .pytest_cache
