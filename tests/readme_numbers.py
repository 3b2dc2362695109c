"""The numbers README.md states: the check of each, and the scanner that finds one that has none.

Every number the README's prose states about a result is one of three kinds
(tests/README.md, "The README's numbers"):

- **checked**: ``<!-- check: NAME -->`` follows it (invisible in the rendered
  Markdown). ``CHECKS[NAME]`` says how a test computes it: the README's
  command that writes it (run when its output is not already in the README
  test's scratch folder), how to read the values from that output, and the
  tolerance, chosen from where the value comes from (a deterministic
  simulation agrees to the digits printed; an IPOPT optimum or an estimate
  from noisy data within a relative tolerance). A check of k values takes
  the last k numbers before its marker in the same paragraph (a table
  belongs to the marker in the paragraph right after it). The stated value
  is read from the README, never written in the test.
- **dated**: its paragraph says ``measured on YYYY-MM-DD`` and names the
  command in backticks (times, speed-ups, anything the machine sets); a
  table is dated by the paragraph right before it.
- **not a measurement**: an input, a definition, a limit, a test's tolerance,
  a citation, a version; ``ALLOWED`` lists the patterns, each with its reason.

``unaccounted(text)`` lists every number of the prose that is none of these.
A number counts when it has a decimal point, an exponent, or at least two
significant digits (``3 joints``, ``Kp = 400``, ``5 harmonics`` are taken as
definitions), its unit apart or attached (``22 s``, ``22s``). The prose is the
README without its fenced and indented code blocks (four spaces after a blank
line, outside a list), inline code spans and HTML comments: the transcripts' output lines
are compared with what the commands print by the README test itself.
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import re
from typing import Callable

import numpy as np

FENCED = re.compile(r"^ *```.*?^ *```[ \t]*$", re.MULTILINE | re.DOTALL)
LIST_ITEM = re.compile(r" {0,3}(?:[-*+]|\d+[.)])(?: |$)")
DATE = re.compile(r"\b\d{4}-\d\d-\d\d\b")
DATED = re.compile(r"measured on \d{4}-\d\d-\d\d")
TOKEN = re.compile(r"<!--\s*check:\s*(?P<check>[\w-]+)\s*-->|<!--.*?-->|`[^`\n]*`"
                   r"|(?<![\w.])(?P<num>[-−+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)(?![\d_]|\.\d)", re.DOTALL)

#: Numbers of the prose that are not measurements: (pattern, why). A number inside a match is allowed.
ALLOWED = (
    (r"(?:Puma|Panda|RA-L|et al\.|Slotine|example) [\d.]+", "a robot's name, a citation or a book's example"),
    (r"Pinocchio [\d.]+", "a version"),
    (r"at most 12 joints|A 12-joint arm|of up to 4 joints|beyond 4 joints|most 150 terms|some 1000",
     "limits of derive and of the closed form"),
    (r"15 n \+ 4", "the length of the parameter vector, by definition"),
    (r"\(n×14n\)|\(14n\)", "the length of the dynamic parameter vector (14 per joint), by definition"),
    (r"more than 1000 terms", "the rule for naming an entry instead of printing it"),
    (r"(?:to|below|segment \() ?1e-\d+", "a tolerance the tests assert"),
    (r"±1000 m|±100 rad|up to 1e6", "the robot file's limits"),
    (r"±180°", "the clipping of a revolute range, by definition"),
    (r"(?:most|than) 2 GiB|at most 50 scenarios|2e5 integration steps|up to a million runs|more than 10",
     "limits on a run's work"),
    (r"least 34 sign changes|above 0\.1 %|window of 40", "the definition of chattering"),
    (r"[\d.]+ kg|payloads 0, 0\.25", "a payload, an input"),
    (r"(?:default|--error-bound \(relative, default) [\d.]+|Kp (?:=|of joint 1 ended on its upper bound) \d+"
     r"|bound 2500|(?:relative change below) 1e-5|in \[0, 1e6\]|at most 64", "a default, a bound or a limit of "
                                                                          "an option"),
    (r"20 % (?:too large|high)|up to 30 %", "a model error, an input"),
    (r"\(noise 1e-4 rad\)|\(noise 0\.02 N m\)", "the recording's noise, an input"),
    (r"95 % of the estimates|5 % of tau_max|\(less 5 %\)", "a test's bound, a plan's margin"),
    (r"1/64|16 to 1000", "the chunk size's default and bounds"),
    (r"beyond 1\.5 × `tau_max`", "the bound beyond which identification refuses a torque, a rule"),
    (r"uses 95 % of tau_max", "the minimum-time plan's torque margin (5 %), an input"),
    (r"[\d.]+ by default", "a default"),
    (r"\(masses and payload 0 to 1e6 kg, inertia entries [^)]*m/s²\)", "the robot file's rules, by definition"),
    (r"Kp_j = 1\.4 ω² m_j, Kd_j = 2\.2 ω m_j, Ki_j = 0\.2 ω³ m_j",
     "the default gains' design (poles -w, -w, -w/5), by definition"),
    (r"min\(25 ω, 0\.5 / Ts\)|; 25 ω keeps|damped at ζ ≈ 0\.1",
     "the default adaptation gain's design (its fastest rate, the damping it gives), by definition"),
    (r"by more than 1e-5 rad or m", "the slack within which a joint is not beyond its limits, a rule"),
    (r"Within 1°|the 1° tolerance", "the study's tolerance, an input"),
)

#: The README test's scratch folder (its blocks' outputs, and links to the checkout's derive/ and generated/).
Folder = pathlib.Path


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """How close a computed value must be to the README's.

    ``digits``: it rounds to the number as printed (within half a unit of its
    last digit); ``rel``: within that relative error, or the printed digits if
    they are coarser; ``below``: at most the stated bound ("within 1e-4 rad");
    ``exact``: equal (a count).
    """

    kind: str
    rel: float = 0.0

    def agrees(self, stated: str, actual: float) -> bool:
        """Whether `actual` is what the README's `stated` says, within this tolerance."""
        stated = stated.replace("−", "-").lower()  # 8.9E-5 as 8.9e-5
        value = float(stated)
        if self.kind == "exact":
            return actual == value
        if self.kind == "below":
            return actual <= value
        mantissa = stated.lstrip("-−+").split("e")[0]
        exponent = int(stated.split("e")[1]) if "e" in stated else 0
        places = len(mantissa.split(".")[1]) if "." in mantissa else 0
        allowed = 0.5 * 10.0 ** (exponent - places) * (1 + 1e-9)
        if self.kind == "rel":
            allowed = max(allowed, self.rel * abs(value))
        return abs(actual - value) <= allowed

    def __str__(self) -> str:
        return {"digits": "to the digits printed", "rel": f"within {self.rel:.0%} (or the digits printed)",
                "below": "at most the stated bound", "exact": "exactly"}[self.kind]


DIGITS, EXACT, BELOW = Tolerance("digits"), Tolerance("exact"), Tolerance("below")


@dataclasses.dataclass(frozen=True)
class Check:
    """How a test computes the numbers a ``<!-- check: NAME -->`` marker follows.

    Attributes
    ----------
    labels : tuple of str
        What each value is, in the README's order (their count is how many
        numbers the marker takes).
    commands : tuple of str
        The README's commands that write `output`, run in order in the
        scratch folder when the README test has not written it already.
    output : str
        The file the values are read from, relative to the scratch folder.
    read : callable
        ``read(folder) -> list of float``, in the README's unit.
    tolerance : Tolerance
    """

    labels: tuple
    commands: tuple
    output: str
    read: Callable[[Folder], list]
    tolerance: Tolerance


def _metrics(folder: Folder, run: str) -> dict:
    return json.loads((folder / run / "summary.json").read_text())["metrics"]


def _simulated(run: str, metric: str, joints, scale: float = 1.0):
    """A reader of one metric of a simulate run's summary.json (absolute values, times `scale`)."""
    return lambda folder: [abs(_metrics(folder, run)[metric][j - 1]) * scale for j in joints]


def _first_chatter(folder: Folder) -> list:
    onset = [t for t in _metrics(folder, "out/pdg-unstable")["chattering_onset"] if t is not None]
    return [min(onset)]


def _adaptive_after_move(folder: Folder) -> list:
    data = np.load(folder / "out/adaptive/results.npz")
    return [float(np.abs(data["error"][data["t"] >= 3.0, 2]).max())]


def _tune(folder: Folder, out: str = "out") -> list:
    summary = json.loads((folder / out / "tune_summary.json").read_text())
    initial, tuned = summary["initial"], summary["optimal"]
    error = [np.mean([s["terms"]["error"] for s in run["scenarios"]]) for run in (initial, tuned)]
    return [100 * summary["torque_at_perfect_tracking"] / tuned["cost"], 100 * (1 - tuned["cost"] / initial["cost"]),
            error[0] / error[1]]


def _tune_joint3(out: str):
    """Kp of joint 3, and its max error with 0.5 kg (deg), of a tune's summary."""
    def read(folder: Folder) -> list:
        summary = json.loads((folder / out / "tune_summary.json").read_text())
        tuned = summary["optimal"]
        heaviest = next(s for s in tuned["scenarios"] if s["scenario"] == "payload=0.5")
        return [tuned["Kp"][2], heaviest["max_error"][2] * DEG]
    return read


def _floor_g(folder: Folder) -> list:
    """g of joint 3 and the Kd / sqrt(Kp) the floor asks for there, from the tuned gains on the floor (zeta 0.5)."""
    summary = json.loads((folder / "out/tune_summary.json").read_text())
    Kp, Kd, zeta = summary["optimal"]["Kp"][2], summary["optimal"]["Kd"][2], summary["damping"]["tuned"][2]
    g = (2 * zeta * math.sqrt(Kp) / Kd) ** 2  # zeta = Kd sqrt(g) / (2 sqrt(Kp))
    return [g, 2 * summary["damping"]["zeta_min"] / math.sqrt(g)]


def _plan_duration(run: str):
    return lambda folder: [json.loads((folder / run / "plan_summary.json").read_text())["plan"]["duration"]]


def _resimulated(run: str):
    """A reader of the peak |tau_demand| / tau_max and |qd| / qd_max (%) of a simulate --plan run."""
    def read(folder: Folder) -> list:
        data = np.load(folder / run / "results.npz")
        joints = json.loads((folder / "generated/rrr/manifest.json").read_text())["joints"]
        tau_max, qd_max = (np.array([joint[key] for joint in joints]) for key in ("tau_max", "qd_max"))
        return [100 * float((np.abs(data["tau_demand"]).max(0) / tau_max).max()),
                100 * float((np.abs(data["qd"]).max(0) / qd_max).max())]
    return read


def _pages(folder: Folder) -> list:
    log = (folder / "out/numbers/pdf/equations_numeric.log").read_text(errors="replace")
    return [float(re.search(r"Output written on .*?\((\d+) pages", log, re.DOTALL)[1])]


def _report(folder: Folder) -> str:
    return (folder / "out/identify/report.md").read_text()


def _design_condition(folder: Folder) -> list:
    found = re.search(r"cond\(W\) (\S+) \(seeded start (\S+?)[;)]", _report(folder))
    return [float(found[2]), float(found[1])]


def _validation(folder: Folder) -> list:
    rows = {}
    for line in _report(folder).splitlines():
        if line.startswith(("| nominal model |", "| identified model")):
            rows[line.split("|")[1].strip().split()[0]] = [float(v) for v in line.strip(" |").split("|")[1:]]
    return rows["nominal"] + rows["identified"]


def _identified_ratio(folder: Folder) -> list:
    nominal = _metrics(folder, "out/numbers/ctc-model-error")["final_error"][2]
    return [1.0, abs(nominal / _metrics(folder, "out/identified")["final_error"][2])]


def _estimated_base():
    import rrr_sym
    from rrr_sym.identify.fixed import estimated_base, fixed_at_zero
    arm = rrr_sym.load("rrr")
    return estimated_base(arm, fixed_at_zero(arm))


def _base_count() -> int:
    import rrr_sym
    return len(rrr_sym.load("rrr").base_parameters.names)


def _study(folder: Folder):
    import pandas as pd

    table = pd.read_csv(folder / "out/robustness/table.csv")
    table["max_error"] = table[["max_error_1", "max_error_2", "max_error_3"]].max(axis=1)  # deg, as the table's
    return table


def _corners(folder: Folder) -> list:
    table = _study(folder)
    payloads, errors = (0.0, 0.2, 0.5, 1.0), (-0.3, 0.0, 0.3)
    values = list(payloads) * 2
    for error in errors:
        values.append(100 * error)
        for controller in ("ctc", "pdg"):
            for payload in payloads:
                row = table[(table.controller == controller) & np.isclose(table.payload, payload)
                            & np.isclose(table.model_error, error)]
                values.append(float(row["max_error"].iloc[0]))
    return values


def _within(folder: Folder) -> list:
    table = _study(folder)
    return [100 * float((table[table.controller == c]["max_error"] <= 1.0).mean()) for c in ("ctc", "pdg")]


def _exact_ctc(folder: Folder) -> list:
    table = _study(folder)
    row = table[(table.controller == "ctc") & np.isclose(table.payload, 0) & np.isclose(table.model_error, 0)]
    return [float(row["max_error"].iloc[0])]


DEG = 180.0 / math.pi
PAYLOAD = ("python -m rrr_sym.simulate --payload 0.5 --out out/numbers/ctc-payload",)
MODEL_ERROR = ("python -m rrr_sym.simulate --payload 0.5 --model-error 0.2 --out out/numbers/ctc-model-error",)
IDENTIFY = ("python -m rrr_sym.identify --out out/identify",)
IDENTIFIED = IDENTIFY + ("python -m rrr_sym.simulate --payload 0.5 --controller-params "
                         "out/identify/identified.toml --out out/identified",)
PLAN = ("python -m rrr_sym.plan --out out/plan", "python -m rrr_sym.simulate --plan out/plan/plan.npz --out out/planned")
STUDY = ("python -m rrr_sym.sweep robustness.toml --out out/robustness",)
#: An estimate from noisy, filtered, closed-loop data after an IPOPT design: the design's last digits follow the
#: BLAS, and the estimate's error follows them (seeds differ by 8x; bench_identify.py).
IDENTIFIED_TOLERANCE = Tolerance("rel", 0.15)

#: Every check a README marker may name.
CHECKS = {
    # "(max errors 0.081°, 0.051°, 0.008°)": a deterministic simulation, so to the digits printed.
    "pdg_max_error": Check(("joint 1 (deg)", "joint 2 (deg)", "joint 3 (deg)"),
                           ("python -m rrr_sym.simulate --controller pdg --kp 100 --kd 8 --out out/pdg",),
                           "out/pdg/summary.json", _simulated("out/pdg", "max_error", (1, 2, 3), DEG), DIGITS),
    # "from t ≈ 1.4 s the torque of joints 2 and 3 chatters": the first onset, to the digits printed.
    "pdg_unstable_chatter": Check(("first chattering onset (s)",),
                                  ("python -m rrr_sym.simulate --controller pdg --kp 100 --kd 10 "
                                   "--out out/pdg-unstable",), "out/pdg-unstable/summary.json", _first_chatter,
                                  DIGITS),
    # "CTC (Kp 400, Kd 40) ends 0.35 rad off on joint 3" with 0.5 kg on the plant: deterministic.
    "ctc_payload_final_error": Check(("joint 3 (rad)",), PAYLOAD, "out/numbers/ctc-payload/summary.json",
                                     _simulated("out/numbers/ctc-payload", "final_error", (3,)), DIGITS),
    # the same with the controller's masses 20 % high: deterministic.
    "ctc_model_error_final_error": Check(("joint 3 (rad)",), MODEL_ERROR, "out/numbers/ctc-model-error/summary.json",
                                         _simulated("out/numbers/ctc-model-error", "final_error", (3,)), DIGITS),
    # "CTC with Ki = 1000 within 1e-4 rad": a bound.
    "ctc_integral_final_error": Check(("joint 3 (rad)",), ("python -m rrr_sym.simulate --ki 1000 --payload 0.5 "
                                                           "--duration 5 --out out/ctc-i",),
                                      "out/ctc-i/summary.json", _simulated("out/ctc-i", "final_error", (3,)), BELOW),
    # "adaptive computed torque 4e-6 rad" (0.5 kg, exact masses): deterministic.
    "adaptive_final_error": Check(("joint 3 (rad)",), ("python -m rrr_sym.simulate --controller adaptive "
                                                       "--payload 0.5 --out out/numbers/adaptive",),
                                  "out/numbers/adaptive/summary.json",
                                  _simulated("out/numbers/adaptive", "final_error", (3,)), DIGITS),
    # "... 0.28 rad and 7e-6 rad" with the masses 20 % high too: deterministic.
    "adaptive_model_error_final_error": Check(
        ("joint 3 (rad)",), ("python -m rrr_sym.simulate --controller adaptive --payload 0.5 --model-error 0.2 "
                             "--out out/adaptive",), "out/adaptive/summary.json",
        _simulated("out/adaptive", "final_error", (3,)), DIGITS),
    # "the adaptive error stays below 2e-4 rad from the end of the move on" (t >= 3 s): a bound.
    "adaptive_after_move": Check(("max |e3| from 3 s (rad)",), ("python -m rrr_sym.simulate --controller adaptive "
                                                                "--payload 0.5 --model-error 0.2 --out out/adaptive",),
                                 "out/adaptive/results.npz", _adaptive_after_move, BELOW),
    # "95 % of the tuned J, so J falls 56 % while the error term falls 25x": IPOPT's optimum, whose last digits
    # follow its stopping point and the BLAS.
    "tune_terms": Check(("torque at perfect tracking / tuned J (%)", "fall of J (%)", "fall of the error term (x)"),
                        ("python -m rrr_sym.tune --out out",), "out/tune_summary.json", _tune, Tolerance("rel", 0.03)),
    # "(95 %, 56 % and 25x without the damping floor, --zeta-min 0)": the same optimum without the floor.
    "tune_terms_no_floor": Check(("torque at perfect tracking / tuned J (%)", "fall of J (%)",
                                  "fall of the error term (x)"),
                                 ("python -m rrr_sym.tune --zeta-min 0 --quiet --out out/numbers/tune-no-floor",),
                                 "out/numbers/tune-no-floor/tune_summary.json",
                                 lambda folder: _tune(folder, "out/numbers/tune-no-floor"), Tolerance("rel", 0.03)),
    # "g of joint 3 0.066 ... Kd >= 3.9 sqrt(Kp)", "Kp of joint 3 at 664 ... 12.7 deg", "(3.5 deg with --zeta-min 0,
    # where that joint's zeta is 0.26)": the same IPOPT optima as tune_terms, so within 3 %.
    "tune_floor_g": Check(("g of joint 3", "Kd / sqrt(Kp) the floor asks"), ("python -m rrr_sym.tune --out out",),
                          "out/tune_summary.json", _floor_g, Tolerance("rel", 0.03)),
    "tune_floor_joint3": Check(("Kp of joint 3", "max error of joint 3 with 0.5 kg (deg)"),
                               ("python -m rrr_sym.tune --out out",), "out/tune_summary.json",
                               _tune_joint3("out"), Tolerance("rel", 0.03)),
    "tune_no_floor_joint3": Check(("max error of joint 3 with 0.5 kg (deg)", "damping ratio of joint 3"),
                                  ("python -m rrr_sym.tune --zeta-min 0 --quiet --out out/numbers/tune-no-floor",),
                                  "out/numbers/tune-no-floor/tune_summary.json",
                                  lambda folder: [_tune_joint3("out/numbers/tune-no-floor")(folder)[1],
                                                  json.loads((folder / "out/numbers/tune-no-floor/tune_summary.json")
                                                             .read_text())["damping"]["tuned"][2]],
                                  Tolerance("rel", 0.03)),
    # "the shortest motion takes 0.582 s ... within 97.1 % of tau_max and ... 96.6 % of qd_max": IPOPT's optimum of
    # a minimum-time NLP, to 0.2 % (its stopping tolerance and the BLAS move the last digits), and its closed loop.
    "plan_duration": Check(("duration (s)",), PLAN, "out/plan/plan_summary.json", _plan_duration("out/plan"),
                           Tolerance("rel", 0.002)),
    "plan_resimulated": Check(("peak |tau| / tau_max (%)", "peak |qd| / qd_max (%)"), PLAN,
                              "out/planned/results.npz", _resimulated("out/planned"), Tolerance("rel", 0.002)),
    "plan_400": Check(("duration (s)", "peak |tau| / tau_max (%)", "peak |qd| / qd_max (%)"),
                      ("python -m rrr_sym.plan --intervals 400 --out out/numbers/plan-400",
                       "python -m rrr_sym.simulate --plan out/numbers/plan-400/plan.npz --out out/numbers/planned-400"),
                      "out/numbers/planned-400/results.npz",
                      lambda folder: (_plan_duration("out/numbers/plan-400")(folder)
                                      + _resimulated("out/numbers/planned-400")(folder)), Tolerance("rel", 0.002)),
    # "cond(W) 334 at the seeded start, 44 after": IPOPT stops the design at its iteration cap, where the BLAS
    # decides the last steps (43.4 here, 44.6 on another machine).
    "identify_condition": Check(("cond(W) at the seeded start", "cond(W) designed"), IDENTIFY,
                                "out/identify/report.md", _design_condition, Tolerance("rel", 0.1)),
    # "the task ends 8.9e-5 rad off on joint 3" with the identified parameters.
    "identified_final_error": Check(("joint 3 (rad)",), IDENTIFIED, "out/identified/summary.json",
                                    _simulated("out/identified", "final_error", (3,)), IDENTIFIED_TOLERANCE),
    "identified_ratio": Check(("1", "nominal / identified final error of joint 3"), IDENTIFIED + MODEL_ERROR,
                              "out/numbers/ctc-model-error/summary.json", _identified_ratio, IDENTIFIED_TOLERANCE),
    # "The validation torque residual falls from 0.12, 1.06, 0.83 N m (nominal model) to 0.0020, 0.0033, ...":
    # the nominal model's residual follows the designed validation run; the identified one the estimate.
    "identify_validation": Check(("nominal joint 1", "nominal joint 2", "nominal joint 3", "identified joint 1",
                                  "identified joint 2", "identified joint 3"), IDENTIFY, "out/identify/report.md",
                                 _validation, IDENTIFIED_TOLERANCE),
    # "It runs the 286 runs": the grid's size.
    "study_runs": Check(("runs",), STUDY, "out/robustness/table.csv", lambda folder: [float(len(_study(folder)))],
                        EXACT),
    # The corners of the study (deterministic simulations): the header's payloads, then per row the model error
    # (%) and the largest error (deg) of CTC and PD+G at each payload.
    "study_corners": Check(("payloads of CTC (kg)",) * 4 + ("payloads of PD+G (kg)",) * 4
                           + (("model error (%)",) + ("max error (deg)",) * 8) * 3,
                           STUDY, "out/robustness/table.csv", _corners, DIGITS),
    "study_exact_model": Check(("CTC max error, exact model (deg)",), STUDY, "out/robustness/table.csv", _exact_ctc,
                               DIGITS),
    "study_within": Check(("CTC runs within 1 deg (%)", "PD+G runs within 1 deg (%)"), STUDY,
                          "out/robustness/table.csv", _within, DIGITS),
    # "on the 25 base parameters": the seed arm's, as derive finds them (the manifest's list).
    "rrr_base_parameters": Check(("base parameters",), (), "generated/rrr/manifest.json",
                                 lambda folder: [float(len(json.loads((folder / "generated/rrr/manifest.json")
                                                                      .read_text())["base_parameters"]["names"]))],
                                 EXACT),
    # "15 of the arm's 25 ... (for the seed arm, 10 of 25)": the base parameters an identification of the seed arm
    # estimates and leaves out, holding the robot file's zero friction and armature at 0 (counts, so exact).
    "rrr_estimated_base": Check(("estimated base parameters",), (), "generated/rrr/manifest.json",
                                lambda folder: [float(len(_estimated_base()))], EXACT),
    "rrr_held_base": Check(("base parameters left out", "base parameters"), (), "generated/rrr/manifest.json",
                           lambda folder: [float(_base_count() - len(_estimated_base())), float(_base_count())],
                           EXACT),
    # "the Panda's 538 kB of C", "2.88 MB of CasADi files": generated/ is byte for byte what derive writes (the
    # freshness test), so their sizes are exact to the digits printed.
    "panda_c_size": Check(("kB",), (), "generated/panda/panda.c",
                          lambda folder: [(folder / "generated/panda/panda.c").stat().st_size / 1e3], DIGITS),
    "panda_casadi_size": Check(("MB",), (), "generated/panda/casadi",
                               lambda folder: [sum(f.stat().st_size for f in (folder / "generated/panda/casadi")
                                                   .iterdir()) / 1e6], DIGITS),
    # "The Puma 560's is printed in full (15 pages)": one pdflatex pass; the page count follows the TeX
    # distribution's fonts and packages, so within 10 %.
    "puma_numeric_pages": Check(("pages",), ("mkdir -p out/numbers/pdf",
                                             "pdflatex -interaction=nonstopmode -halt-on-error -output-directory "
                                             "out/numbers/pdf generated/puma560/equations_numeric.tex"),
                                "out/numbers/pdf/equations_numeric.log", _pages, Tolerance("rel", 0.1)),
}


@dataclasses.dataclass(frozen=True)
class Number:
    """A number of the README's prose: its text, where it is (line, paragraph, offset) and its context."""

    text: str
    line: int
    paragraph: int
    start: int
    context: str

    @property
    def counts(self) -> bool:
        """Whether the scanner asks it to be checked, dated or allowed (see the module's docstring)."""
        digits = self.text.lstrip("-−+").lower()
        return "." in digits or "e" in digits or len(digits.rstrip("0")) >= 2


@dataclasses.dataclass(frozen=True)
class Marker:
    """A ``<!-- check: NAME -->`` marker, its line and the numbers it takes."""

    name: str
    line: int
    numbers: tuple


@dataclasses.dataclass(frozen=True)
class Reading:
    """What `read` finds in the README: its prose's numbers, markers and dated paragraphs."""

    numbers: tuple
    markers: tuple
    dated: frozenset
    allowed: tuple


def _blank_indented_code(text: str) -> str:
    """``text`` with its indented code blocks blanked (Markdown's rule): lines of four spaces or more that follow a
    blank line or another such line, outside a list. A line so indented in a list (a nested item, a continuation)
    or right after a paragraph's line is prose."""
    lines = text.split("\n")
    code, context_is_list, previous = False, False, ""
    for k, line in enumerate(lines):
        if not line.strip():
            previous = line
            continue
        if line.startswith("    ") and not context_is_list and (code or not previous.strip()):
            code = True
            lines[k] = " " * len(line)
        else:
            code = False
            if not line.startswith("    "):  # a line that sets the context: a list item or its continuation
                context_is_list = bool(LIST_ITEM.match(line)) or (line.startswith(" ") and context_is_list)
        previous = line
    return "\n".join(lines)


def prose(text: str) -> str:
    """The README with code blocks and dates blanked (same length and lines), inline code and comments kept."""
    blank = lambda m: re.sub(r"[^\n]", " ", m.group(0))  # noqa: E731
    return DATE.sub(blank, _blank_indented_code(FENCED.sub(blank, text)))


def paragraphs(text: str):
    """``(start, end)`` character spans of the blank-line-separated paragraphs of `text`."""
    spans, start = [], 0
    for gap in re.finditer(r"\n[ \t]*\n", text):
        spans.append((start, gap.start()))
        start = gap.end()
    return spans + [(start, len(text))]


def read(text: str) -> Reading:
    """The numbers, markers, dated paragraphs and allowed spans of the README `text`.

    A paragraph is dated when it says ``measured on YYYY-MM-DD`` and holds a
    command in backticks; a table (a paragraph of ``|`` rows) is dated by the
    paragraph before it. A marker takes the numbers before it in its
    paragraph, or those of the paragraph before it when it stands alone (a
    marker after a table).
    """
    blanked = prose(text)
    spans = paragraphs(text)
    dated, allowed = set(), []
    for k, (a, b) in enumerate(spans):
        if (DATED.search(text[a:b]) and "`" in text[a:b]) or (text[a:b].lstrip().startswith("|") and k - 1 in dated):
            dated.add(k)
        flat = blanked[a:b].replace("\n", " ")
        allowed += [(a + m.start(), a + m.end()) for pattern, _ in ALLOWED for m in re.finditer(pattern, flat)]
    numbers, markers, paragraph = [], [], 0
    for m in TOKEN.finditer(blanked):
        while m.start() >= spans[paragraph][1]:
            paragraph += 1
        line = blanked.count("\n", 0, m.start()) + 1
        if m["num"]:
            context = blanked[max(0, m.start() - 40):m.end() + 20].replace("\n", " ")
            numbers.append(Number(m["num"], line, paragraph, m.start(), context.strip()))
        elif m["check"]:
            k = len(CHECKS[m["check"]].labels) if m["check"] in CHECKS else 0
            before = [n for n in numbers if n.paragraph == paragraph]
            if not before and numbers:
                before = [n for n in numbers if n.paragraph == numbers[-1].paragraph]
            markers.append(Marker(m["check"], line, tuple(before[len(before) - k:] if k else ())))
    return Reading(tuple(numbers), tuple(markers), frozenset(dated), tuple(allowed))


def unaccounted(text: str) -> list:
    """The numbers of the prose that count as results and are neither checked, dated nor allowed."""
    found = read(text)
    checked = {n.start for marker in found.markers for n in marker.numbers}
    return [n for n in found.numbers
            if n.counts and n.start not in checked and n.paragraph not in found.dated
            and not any(a <= n.start < b for a, b in found.allowed)]
