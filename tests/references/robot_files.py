"""Robot files written from dicts: a valid two-link arm (`BASE`) and the changes that make its variants.

`variant(change)` is a deep copy of `BASE` with ``change`` applied (`set_link`,
`del_link`, `set_top` build the usual ones), `to_toml` prints a dict as a robot
file (NaN, infinities and non-printable characters included, which a TOML
library would refuse to write) and `write` puts one in a folder.
"""
from __future__ import annotations

import copy
import math


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        text = v.replace("\\", "\\\\").replace('"', '\\"')
        return '"' + "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in text) + '"'
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    return str(v)


def to_toml(data: dict) -> str:
    lines = []
    for key, value in data.items():
        if key not in ("links", "tool") or not isinstance(value, (list, dict)) or value == []:
            lines.append(f"{key} = {toml_value(value)}")
    for link in data["links"] if isinstance(data.get("links"), list) else []:
        lines.append("[[links]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in link.items()]
    if isinstance(data.get("tool"), dict):
        lines.append("[tool]")
        lines += [f"{k} = {toml_value(v)}" for k, v in data["tool"].items()]
    return "\n".join(lines) + "\n"


BASE = {
    "name": "arm",
    "convention": "standard",
    "gravity": [0.0, 0.0, -9.81],
    "links": [
        {"joint": "revolute", "a": 0.0, "alpha": "pi/2", "d": 0.2, "theta": 0.0, "mass": 1.0,
         "com": [0.0, -0.1, 0.0], "inertia": [0.01, 0.002, 0.01, 0.0, 0.0, 0.0]},
        {"joint": "revolute", "a": 0.3, "alpha": 0.0, "d": 0.0, "theta": 0.0, "mass": 1.0,
         "com": [-0.15, 0.0, 0.0], "inertia": [0.001, 0.008, 0.008, 0.0, 0.0, 0.0]},
    ],
    "tool": {"xyz": [0.05, 0.0, 0.0]},
}


def write(tmp_path, data, name="robot.toml"):
    path = tmp_path / name
    path.write_text(to_toml(data) if isinstance(data, dict) else data)
    return path


def variant(change):
    data = copy.deepcopy(BASE)
    change(data)
    return data


def set_link(i, key, value):
    def change(d):
        d["links"][i - 1][key] = value
    return change


def del_link(i, key):
    def change(d):
        del d["links"][i - 1][key]
    return change


def set_top(key, value):
    def change(d):
        d[key] = value
    return change
