"""gyrocal validate INPUT [--reference START:END | --reference-file F] [--report-dir DIR]: the bias
learned while walking against a static reference period (the paper's Table III), with a report folder
(report.md, bias.png, timeline.png, report.json; see app/report.py).

    gyrocal validate WALK --reference-file mocap-truth.json [--reference-walk NAME]

scores against a ground truth instead (a mocap-truth.json walk, a small JSON or a bias CSV: see
app/io/reference_file.py), with its +-, the pass mark and the 3-sigma coverage (app/truth.py).

    gyrocal validate DIR [--jobs N]   every recording in a folder, with Table IV (RMS per context)

For a folder that is not itself a recording, each entry (file or subfolder) that the readers accept
is validated; the ones that cannot be read or have no reference are listed with their one-line reason.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from drivers.errors import GyrocalError
from estimator.scoring import score_estimates

from ..replay import replay_recording, replay_summary
from .args import DEFAULT_GYRO_SCALE, add_calibrator_arguments, add_reference_arguments, config_from_args, dps_triplet
from .inputs import load_input, reference_from_files, resolve_reference

DEG = math.pi / 180.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="a recording, or a folder of recordings (batch)")
    add_reference_arguments(p)
    p.add_argument("--inject-gyro-bias-dps", metavar="X,Y,Z", type=dps_triplet)
    p.add_argument("--band-dps", type=float, default=0.2, help="convergence band (deg/s)")
    p.add_argument("--json", metavar="OUT.json", help="write the figures (batch: the summary) as JSON")
    p.add_argument("--report-dir", metavar="DIR",
                   help="report folder (default reports/<input name>/; batch: one subfolder per recording)")
    p.add_argument("--no-report", action="store_true", help="print the tables only, write no report folder")
    p.add_argument("--no-plots", action="store_true", help="report without the PNG plots")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="parallel processes for a folder")
    add_calibrator_arguments(p)
    p.add_argument("--no-progress", action="store_true")


def _default_report_dir(path: str) -> Path:
    p = Path(path)
    return Path("reports") / (p.stem if p.is_file() else p.name)


def validate_one(path: str, opts: dict) -> dict:
    """Validate one recording; returns its figures (deg/s) and writes its report folder if asked.

    ``opts``: span, file_ref, truth (a ReferenceSource), truth_walk, inject, band, accel_coupling, gyro_scale,
    no_mag, report_dir (None: no report), plots, progress. Top-level and picklable, for the process pool.
    """
    from ..io import describe

    rec = load_input(path)
    truth = opts["truth"].select(opts.get("truth_walk"), path) if opts.get("truth") is not None else None
    ref, t_end, ref_desc, ref_period = resolve_reference(rec, path, opts.get("span"), None, opts.get("inject"),
                                                         file_ref=opts.get("file_ref"), truth=truth)
    cfg = config_from_args(argparse.Namespace(accel_coupling=opts.get("accel_coupling", "tight"),
                                              no_mag=opts.get("no_mag", False),
                                              gyro_scale=opts.get("gyro_scale", DEFAULT_GYRO_SCALE),
                                              latitude=opts.get("latitude", 45.0),
                                              gyro_noise=opts.get("gyro_noise")))
    res = replay_recording(rec, inject_gyro_bias_dps=opts.get("inject"), config=cfg,
                           progress=opts.get("progress", False))
    if res.t_s.size == 0:
        raise GyrocalError(f"{path}: too short to calibrate")
    band = opts.get("band", 0.2)
    t0 = float(rec.t_s[0])
    truth_out = None
    ref_scored = ref / DEG
    if truth is not None:
        from ..truth import score_result, truth_on_epochs, truth_summary

        ref_scored = truth_on_epochs(truth, res.t_s, t0, opts.get("inject"))[0]
        truth_out = truth_summary(truth, score_result(res, truth, t0, opts.get("inject")))
    scores = score_estimates(res.t_s, res.bias_rad_s / DEG, ref_scored, band, t_end=t_end)
    out = {
        "name": Path(path).name,
        "path": str(path),
        "context": rec.meta.get("context"),
        "reference": ref_desc,
        "reference_dps": (ref / DEG).tolist(),
        "scored_until_s": t_end - t0,
        "band_dps": band,
        "scores": scores,
        "axes": {a: {"conv_time_s": s["conv_time_s"], "rms_after_conv_deg_s": s["rms_after_conv"],
                     "rms_last_deg_s": s["rms_last"], "final_err_deg_s": s["final_err"]}
                 for a, s in scores.items()},
        "samples_per_s": res.samples_per_s,
        "truth": truth_out,
        "report": None,
    }
    if opts.get("report_dir") is not None:
        from ..report import write_report

        folder = Path(opts["report_dir"])
        write_report(folder, name=Path(path).name, description=describe(rec), res=res, t0=t0, ref_rad_s=ref,
                     ref_desc=ref_desc, ref_period=ref_period, t_end=t_end, band_dps=band, scores=scores,
                     summary=replay_summary(res), plots=opts.get("plots", True), truth=truth_out)
        out["report"] = str(folder)
    return out


def _batch_item(path: str, opts: dict):
    """(result, None) or (None, one-line reason): a recording that cannot be validated is listed."""
    try:
        return validate_one(path, opts), None
    except GyrocalError as err:
        why = str(err).splitlines()[0] if str(err) else type(err).__name__
        return None, why[len(path) + 2:] if why.startswith(f"{path}: ") else why  # listed under its path
    except Exception as err:  # a reader or estimator failure on one file must not end the batch
        return None, f"internal error ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"


def is_batch_folder(path: str) -> bool:
    """A folder that is not itself a recording (a Tyrex recording is a folder too)."""
    from ..io import detect_format

    p = Path(path)
    if not p.is_dir():
        return False
    try:
        detect_format(p)
    except GyrocalError:
        return True
    return False


def batch_entries(folder: Path) -> list[Path]:
    """Every file and subfolder of ``folder`` in name order, hidden ones left out."""
    try:
        return sorted(p for p in folder.iterdir() if not p.name.startswith("."))
    except OSError as err:
        raise GyrocalError(f"{folder}: cannot list the folder ({err.strerror or err})") from None


def run_batch(args, opts: dict) -> int:
    from ..report import context_summary, context_table_lines, jsonable, write_batch_summary

    folder = Path(args.input)
    entries = batch_entries(folder)
    if not entries:
        raise GyrocalError(f"{folder}: the folder is empty")
    root = Path(args.report_dir) if args.report_dir else _default_report_dir(args.input)
    names: dict[Path, str] = {}
    for p in entries:
        stem = p.stem if p.is_file() else p.name
        names[p] = p.name if any(q.stem == stem and q != p for q in entries if q.is_file()) else stem
    jobs = max(1, int(args.jobs))
    results: dict[Path, dict] = {}
    skipped: list[tuple[str, str]] = []
    from tqdm import tqdm

    bar = tqdm(total=len(entries), unit="rec", file=sys.stderr, desc="validate",
               disable=bool(args.no_progress), leave=False)

    def item_opts(p):
        o = dict(opts)
        o["report_dir"] = None if args.no_report else str(root / names[p])
        return o

    def take(p, outcome):
        res, why = outcome
        if res is None:
            skipped.append((str(p), why))
        else:
            results[p] = res
        bar.update(1)

    if jobs == 1:
        for p in entries:
            take(p, _batch_item(str(p), item_opts(p)))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=min(jobs, len(entries))) as pool:
            futs = {pool.submit(_batch_item, str(p), item_opts(p)): p for p in entries}
            for fut in as_completed(futs):
                take(futs[fut], fut.result())
    bar.close()
    ordered = [results[p] for p in entries if p in results]
    skipped.sort()
    print(f"{folder}: {len(ordered)} recording(s) validated, {len(skipped)} skipped; band {args.band_dps} deg/s")
    for r in ordered:
        conv = " ".join(f"{r['scores'][a]['conv_time_s']:6.1f}" for a in "xyz")
        rms = " ".join(f"{r['scores'][a]['rms_after_conv']:6.3f}" for a in "xyz")
        last = " ".join(f"{r['scores'][a]['rms_last']:6.3f}" for a in "xyz")
        print(f"  {r['name'][:40]:40s} {str(r['context'] or '-'):10s} conv {conv} | rms {rms} | last60 {last}")
    for p, why in skipped:
        print(f"  skipped {p}: {why}")
    if ordered:
        print("Table IV: RMS per axis per context (deg/s)")
        for line in context_table_lines(context_summary(ordered)):
            print(line)
    content = None
    if not args.no_report:
        content = write_batch_summary(root, source=str(folder), results=ordered, skipped=skipped,
                                      band_dps=args.band_dps)
        print(f"report: {root / 'summary.md'}")
    if args.json:
        if content is None:
            content = {"source": str(folder), "band_dps": args.band_dps, "contexts": context_summary(ordered),
                       "recordings": [{k: r[k] for k in ("name", "context", "reference", "axes")} for r in ordered],
                       "skipped": [{"path": p, "reason": why} for p, why in skipped]}
        _write_json(args.json, jsonable(content))
    if not ordered:
        raise GyrocalError(f"{folder}: no recording could be validated ({len(skipped)} skipped)")
    return 0


def _write_json(path, content) -> None:
    try:
        Path(path).write_text(json.dumps(content, indent=2) + "\n")
    except OSError as err:
        raise GyrocalError(f"{path}: cannot write ({err.strerror or err})") from None


def run(args) -> int:
    if args.jobs < 1:
        raise GyrocalError(f"--jobs must be >= 1, got {args.jobs}")
    if args.reference and args.reference_file:
        raise GyrocalError("give either --reference or --reference-file, not both")
    from ..truth import split_reference_files, truth_lines

    truth, static_files = split_reference_files(args.reference_file, args.reference_walk)
    file_ref = reference_from_files(static_files) if static_files else None
    opts = {"span": args.reference, "file_ref": file_ref, "truth": truth, "truth_walk": args.reference_walk,
            "inject": args.inject_gyro_bias_dps,
            "band": args.band_dps, "accel_coupling": args.accel_coupling, "gyro_scale": args.gyro_scale,
            "no_mag": args.no_mag, "latitude": args.latitude, "gyro_noise": args.gyro_noise,
            "plots": not args.no_plots, "progress": None if not args.no_progress else False}
    if is_batch_folder(args.input):
        opts["progress"] = False
        return run_batch(args, opts)
    opts["report_dir"] = None if args.no_report else str(args.report_dir or _default_report_dir(args.input))
    out = validate_one(args.input, opts)
    scores, ref_dps = out["scores"], np.asarray(out["reference_dps"])
    print(f"reference: {out['reference']}; scored up to {out['scored_until_s']:.1f} s; band {args.band_dps} deg/s")
    print(f"{'':22s}{'X':>10s}{'Y':>10s}{'Z':>10s}")
    print(f"{'Reference (deg/s)':22s}" + "".join(f"{v:10.3f}" for v in ref_dps))
    print(f"{'RMS after conv.':22s}" + "".join(f"{scores[a]['rms_after_conv']:10.3f}" for a in "xyz"))
    print(f"{'Convergence (s)':22s}" + "".join(f"{scores[a]['conv_time_s']:10.1f}" for a in "xyz"))
    print(f"{'RMS last 60 s':22s}" + "".join(f"{scores[a]['rms_last']:10.3f}" for a in "xyz"))
    if out["truth"] is not None:
        print("\n".join(truth_lines(out["truth"])))
    if out["report"]:
        print(f"report: {Path(out['report']) / 'report.md'}")
    if args.json:
        from ..report import jsonable

        _write_json(args.json, {"reference_dps": out["reference_dps"], "reference": out["reference"],
                                "scored_until_s": out["scored_until_s"], "band_dps": args.band_dps,
                                "axes": scores, "samples_per_s": out["samples_per_s"],
                                **({"truth": jsonable(out["truth"])} if out["truth"] is not None else {})})
    return 0
