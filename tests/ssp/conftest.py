"""Fixtures of the SSP tests: the msd-pd scenario exported once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MSD_PD = ROOT / "scenarios" / "msd-pd.toml"


@pytest.fixture(scope="session")
def msd_ssp(tmp_path_factory) -> Path:
    from cosim.ssp import export_ssp

    return export_ssp(MSD_PD, tmp_path_factory.mktemp("ssp") / "msd-pd.ssp")
