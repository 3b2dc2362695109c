# rrr_sym: derive robot models, test, benchmark.
PYTHON ?= python
ROBOTS := $(sort $(wildcard derive/robots/*.toml))

.PHONY: derive check-generated test bench clean

## regenerate generated/<name>/ for every robot in derive/robots/
derive:
	$(PYTHON) -m derive $(ROBOTS) --out generated

## fail if generated/ differs from a fresh derivation
check-generated:
	@tmp=$$(mktemp -d); \
	$(PYTHON) -m derive $(ROBOTS) --out $$tmp --quiet && \
	diff -r generated $$tmp && echo "generated/ is fresh"; \
	status=$$?; rm -rf $$tmp; exit $$status

test:
	$(PYTHON) -m pytest -q

bench:
	$(PYTHON) benchmarks/bench_derive.py
	$(PYTHON) benchmarks/bench_dynamics.py
	$(PYTHON) benchmarks/bench_simulate.py
	$(PYTHON) benchmarks/bench_tune.py

clean:
	rm -rf out build dist src/*.egg-info .pytest_cache
