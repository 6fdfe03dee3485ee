"""Sweep plans: lists of override dictionaries."""

from __future__ import annotations

import itertools
import math
import tomllib

import numpy as np

from ..errors import ScenarioError

__all__ = ["plan_grid", "plan_from_scenario", "parse_set_options"]


def _value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set_options(items: list[str]) -> dict[str, list]:
    """``["a.b=1,2", "c=x"]`` -> ``{"a.b": [1, 2], "c": ["x"]}``."""
    out: dict[str, list] = {}
    for item in items or []:
        key, eq, values = item.partition("=")
        if not eq or not key.strip() or not values.strip():
            raise ScenarioError(f"--set {item!r}: expected name=value1,value2,...")
        out[key.strip()] = [_value(v.strip()) for v in values.split(",")]
    return out


def plan_grid(parameters: dict[str, list]) -> list[dict]:
    """The Cartesian product of the value lists, in the order given."""
    for k, v in parameters.items():
        if not isinstance(v, list) or not v:
            raise ScenarioError(f"sweep parameter {k}: expected a non-empty list of values, got {v!r}")
    keys = list(parameters)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(parameters[k] for k in keys))]


def plan_from_scenario(sweep: dict, src: str) -> list[dict]:
    where = f"scenario {src}: sweep"
    if not sweep:
        raise ScenarioError(f"{where}: the scenario has no [sweep] table; give --set name=v1,v2,...")
    kind = sweep.get("kind", "grid")
    allowed = {"grid": {"kind", "parameters"}, "list": {"kind", "runs"}, "random": {"kind", "parameters", "n", "seed"}}
    if kind not in allowed:
        raise ScenarioError(f"{where}.kind = {kind!r}: use grid, list or random")
    unknown = sorted(set(sweep) - allowed[kind])
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r} for a {kind} sweep")
    if kind == "grid":
        return plan_grid(_flat(sweep.get("parameters", {})))
    if kind == "list":
        runs = sweep.get("runs")
        if not isinstance(runs, list) or not runs or not all(isinstance(r, dict) for r in runs):
            raise ScenarioError(f"{where}.runs: expected a non-empty array of tables")
        return [_flat(r) for r in runs]
    n, seed = sweep.get("n"), sweep.get("seed", 0)
    if not isinstance(n, int) or n <= 0:
        raise ScenarioError(f"{where}.n = {n!r}: expected a positive integer")
    rng = np.random.default_rng(seed)
    params = _flat(sweep.get("parameters", {}))
    plan = []
    for _ in range(n):
        run = {}
        for k, rng_spec in params.items():
            if not (isinstance(rng_spec, list) and len(rng_spec) == 2 and all(isinstance(x, (int, float)) for x in rng_spec)):
                raise ScenarioError(f"{where}.parameters.{k} = {rng_spec!r}: expected [low, high]")
            lo, hi = rng_spec
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ScenarioError(f"{where}.parameters.{k}: low {lo} > high {hi}")
            run[k] = float(rng.uniform(lo, hi))
        plan.append(run)
    return plan


def _flat(table: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_flat(v, key))
        else:
            out[key] = v
    return out
