"""The ``cosim ssp`` subcommand: ``cosim ssp export`` and ``cosim ssp run``."""

from __future__ import annotations

from pathlib import Path

__all__ = ["add_parser"]


def add_parser(sub) -> None:
    s = sub.add_parser("ssp", help="export a scenario as an SSP 1.0 archive, or run an SSP")
    ssub = s.add_subparsers(dest="ssp_command", required=True)
    e = ssub.add_parser("export", help="write a scenario's system (with exported FMUs) as an .ssp")
    e.add_argument("scenario")
    e.add_argument("-o", "--out", help="the .ssp file (default build/ssp/<scenario>.ssp)")
    e.set_defaults(func=cmd_export)
    r = ssub.add_parser("run", help="run an .ssp (or a folder with SystemStructure.ssd) with our master")
    r.add_argument("ssp")
    r.add_argument("--out", help="results folder (default results/ssp-<name>)")
    r.add_argument("--stop-time", type=float, help="stop time [s] (default: the SSD's DefaultExperiment)")
    r.set_defaults(func=cmd_run)


def cmd_export(args) -> int:
    from .exporter import export_ssp

    out = Path(args.out) if args.out else Path("build") / "ssp" / f"{Path(args.scenario).stem}.ssp"
    path = export_ssp(args.scenario, out)
    print(f"ssp        {path} (SSP 1.0, schema-valid)")
    return 0


def cmd_run(args) -> int:
    from ..master import Master
    from ..scenario.recorder import CSVSink
    from ..timebase import seconds_to_ns
    from .importer import read_ssp

    src = Path(args.ssp)
    stop_ns = seconds_to_ns(args.stop_time, "--stop-time") if args.stop_time is not None else None
    imported = read_ssp(src, stop_ns=stop_ns)
    out = Path(args.out) if args.out else Path("results") / f"ssp-{src.stem}"
    csv_path = out / "results.csv"
    sink = CSVSink(csv_path)
    master = Master(
        imported.system, method=imported.method, record=imported.record,
        record_interval_ns=imported.record_interval_ns, sink=sink,
    )
    try:
        info = master.run(imported.stop_ns)
    except BaseException:
        master.terminate()
        raise
    print(f"ssp        {src}  ({'with' if imported.annotated else 'without'} rehab-cosim annotations)")
    print(f"status     {info.status}  reached {info.reached_ns / 1e9:.6g} of {imported.stop_ns / 1e9:.6g} s")
    print(f"order      {' -> '.join(info.order)}")
    if imported.defaulted_inputs:
        print(f"inputs     at their start values: {', '.join(imported.defaulted_inputs)}")
    print(f"results    {csv_path}  ({sink.rows_written} rows)")
    return 0
