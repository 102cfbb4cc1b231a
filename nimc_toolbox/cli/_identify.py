"""``nimc identify``: learn a fuzzy inverse from a logged CSV (or Parquet) file, no model."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from .._files import check_destination
from ..design import MIN_SPAN_SHARE, IdentificationData, identify_from_data
from ..exceptions import InvalidParameterError
from ..filters import design_filter
from ._common import add_output_options, check_outputs, parse_pairs, save_figure, write_json

__all__ = ["add_parser", "run"]


def _read(args: argparse.Namespace) -> IdentificationData:
    inputs = tuple(s.strip() for s in args.input.split(","))
    outputs = tuple(s.strip() for s in args.output.split(","))
    kw: dict[str, Any] = {"time": args.time, "inputs": inputs, "outputs": outputs}
    if Path(args.data).suffix.lower() in (".parquet", ".pq"):
        data = IdentificationData.from_parquet(args.data, **kw)
    else:
        data = IdentificationData.from_csv(args.data, **kw)
    if args.time_unit is not None:  # the log's time column in hours, ms, ...
        data = dataclasses.replace(data, units={**data.units, "t": args.time_unit})
    return data


def run(args: argparse.Namespace) -> int:
    """Read the log, identify (order from the data unless --order), save the inverse."""
    check_outputs(args)
    if args.filter_ts is None or not args.filter_ts > 0:
        raise InvalidParameterError(f"--filter-ts must be a positive number, got {args.filter_ts}")
    try:  # before the identification (seconds to minutes): a refusal loses no work
        check_destination(args.out, overwrite=args.overwrite, suffix=".npz")
    except InvalidParameterError as exc:
        text = str(exc).replace("pass overwrite=True", "pass --overwrite")
        raise InvalidParameterError(f"--out: {text}") from None
    data = _read(args)
    order: Any = "auto" if args.order in (None, "auto") else int(args.order)
    top = 4 if order == "auto" else order
    zeta = None if top == 1 else args.zeta
    F = design_filter(args.filter_ts, zeta, order=top)
    if args.n_mf not in (None, "auto") and not str(args.n_mf).isdigit():
        raise InvalidParameterError(f"--n-mf must be a whole number or auto, got {args.n_mf!r}")
    n_mf: Any = "auto" if args.n_mf in (None, "auto") else int(args.n_mf)
    region = None if args.region is None else parse_pairs(args.region, "--region")
    res = identify_from_data(
        data,
        F,
        order=order,
        n_mf=n_mf,
        closed_loop=args.closed_loop,
        select=args.select,
        region=region,
    )
    print(repr(data))
    if res.selection is not None:
        s = res.selection
        print(f"order {res.order}: {s.rule}")
        for m, q, v in zip(s.candidates, s.lipschitz, s.validation_rms, strict=True):
            print(f"  m = {m}: Lipschitz index {q:.4g}, held-out error {v:.4g}")
    else:
        print(f"order {res.order} (given)")
    print(
        f"window {list(res.window)} samples, noise sd {[f'{v:.3g}' for v in res.noise_sd]}, "
        f"held-out u error {[f'{v:.3g}' for v in res.validation_rms]} of its spread, "
        f"rules covered {[f'{c.covered:.0%}' for c in res.coverage]}"
    )
    for note in res.notes:
        print(f"  note: {note}")
    path = res.inverse.save(args.out, overwrite=args.overwrite)
    print(f"wrote {path} (use it: nimc simulate PLANT --controller fuzzy --inverse {path})")
    if args.json:
        sel = res.selection
        write_json(
            args.json,
            {
                "order": res.order,
                "candidates": None if sel is None else list(sel.candidates),
                "lipschitz": None if sel is None else sel.lipschitz,
                "validation_rms_by_order": None if sel is None else sel.validation_rms,
                "rule": None if sel is None else sel.rule,
                "window": list(res.window),
                "noise_sd": list(res.noise_sd),
                "validation_rms": res.validation_rms,
                "covered": [c.covered for c in res.coverage],
                "region_span_share": None if res.span is None else list(res.span.share),
                "notes": list(res.notes),
            },
            overwrite=args.overwrite,
        )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
        if res.selection is not None:
            res.selection.plot(axes[0])
        else:
            axes[0].set_axis_off()
        res.plot_validation(axes[1])
        fig.tight_layout()
        save_figure(fig, args.plot, overwrite=args.overwrite)
    return 0


def add_parser(sub: Any) -> None:
    """Register ``nimc identify``."""
    s = sub.add_parser(
        "identify",
        help="learn a fuzzy inverse from logged data (no model; order from the data)",
        description="Read a log (CSV with a header, or Parquet), estimate the outputs' "
        "derivatives, choose the plant order (Lipschitz quotients and cross-validated "
        "fits) unless --order is given, fit the FBF inverse, validate it on the held-out "
        "end of the log and save it as .npz.",
    )
    s.add_argument("data", metavar="DATA", help="the log: .csv (header row) or .parquet")
    s.add_argument("--input", default="u", help="input column(s), comma-separated")
    s.add_argument("--output", default="y", help="output column(s), comma-separated")
    s.add_argument("--time", default="t", help="time column")
    s.add_argument(
        "--time-unit", help="unit of the time column, for the text (default s; e.g. h, ms)"
    )
    s.add_argument("--filter-ts", type=float, required=True, help="the loop filter's settling time")
    s.add_argument("--zeta", type=float, default=0.9, help="the filter's damping")
    s.add_argument("--order", default="auto", help="plant order, or auto (default)")
    s.add_argument(
        "--region",
        metavar="LOW:HIGH[,LOW:HIGH]",
        help="the outputs' operating region, one per output: samples outside it are left "
        f"out, and a log spanning less than {100 * MIN_SPAN_SHARE:.0f} %% of it is flagged "
        "(default: the whole log)",
    )
    s.add_argument(
        "--n-mf",
        default="auto",
        help="Gaussian terms per feature, or auto (default: chosen by the held-out error, "
        "or by --select loop)",
    )
    s.add_argument(
        "--select",
        choices=("held-out", "loop"),
        default="held-out",
        help="how the smoothing window and the terms are chosen: the held-out error of u "
        "(default) or the NIMC run on a forward model of the log (one input and output)",
    )
    s.add_argument(
        "--closed-loop",
        action="store_true",
        help="the log is of the plant under a controller that saw the noisy sensor",
    )
    s.add_argument("--out", required=True, help="the inverse's .npz file")
    add_output_options(s)
    s.set_defaults(func=run)
