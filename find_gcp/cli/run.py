"""``find-gcp run JOB.toml``: run a job file (settings written once, run on every flight).

Command-line flags override the job file (defaults < preset < job file < flags, see
``find_gcp.config``). ``--dry-run`` checks everything and lists the photos that would be
processed, without reading one. Also home of :func:`execute`, shared with ``detect --config``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any, Dict

from ..config import Job, load_job
from ..pipeline import run as run_job
from ..pipeline import no_job_photos, read_job_points, select_images
from ..summary import print_summary
from .progress import progress_bar, wanted

logger = logging.getLogger("find_gcp.cli")


def add_job_flags(g: argparse._ArgumentGroup) -> None:
    """Flags shared by ``run`` and ``detect``: parallelism, the resume cache, the position check."""
    g.add_argument("-j", "--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: the job file's, else one per core; 1: no pool)")
    g.add_argument("--no-cache", action="store_true", help="do not read or write the resume cache")
    g.add_argument("--rebuild", action="store_true", help="ignore the resume cache and process every photo again")
    g.add_argument("--no-position-check", action="store_true",
                   help="write GCP observations even where the photo's GPS position says it cannot show the GCP")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from .detect import FIND_GCP_FLAGS, FIND_GCP_SWITCHES

    p = sub.add_parser("run", help="run a TOML job file (folders, detector, coordinates, outputs)",
                       description="Run a TOML job file; flags given here override it. See sample_configs/.")
    p.add_argument("job", metavar="JOB.toml", help="the job file")
    g = p.add_argument_group("run")
    g.add_argument("--dry-run", action="store_true", help="check the job and list the photos it would process")
    g.add_argument("--strict", action="store_true", help="exit 1 if any photo or marker had a problem (outputs are still written)")
    g.add_argument("--limit", type=int, help="keep the N best observations of each GCP")
    add_job_flags(g)
    g.add_argument("-v", "--verbose", action="count", default=0, help="more messages on stderr (-vv: debug)")
    g.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr, no progress bar or summary")
    d = p.add_argument_group("detector settings (override the job file)")
    from ..detect import PRESETS

    d.add_argument("--preset", default=None, choices=sorted(PRESETS), help="starting values of the detector settings")
    d.add_argument("-d", "--dict", default=None, help="marker dictionary: Find-GCP number or name")
    for flag, name, kind, text in FIND_GCP_FLAGS:
        d.add_argument(flag, dest=f"aruco_{name}", type=kind, default=None, metavar="N", help=f"{text} ({name})")
    for flags, name, text in FIND_GCP_SWITCHES:
        d.add_argument(*flags, dest=f"aruco_{name}", action="store_const", const=True, default=None,
                       help=f"{text} ({name})")
    return p


def common_overrides(args: argparse.Namespace) -> Dict[str, Any]:
    from .detect import detector_overrides

    return {"preset": args.preset, "dictionary": args.dict, "detector": detector_overrides(args),
            "limit": args.limit, "workers": args.workers, "no_cache": args.no_cache, "rebuild": args.rebuild,
            "strict": args.strict, "no_position_check": args.no_position_check}


def run(args: argparse.Namespace) -> int:
    job = load_job(args.job, common_overrides(args))
    if args.dry_run:
        return dry_run(job)
    return execute(job, quiet=args.quiet)


def dry_run(job: Job, out=None) -> int:
    """List the photos (one per line, stdout) and what the job would do (stderr)."""
    from ..cache import ResultCache

    out = out or sys.stdout
    points = read_job_points(job)
    images, problems, skipped = select_images(job)
    cache = ResultCache(job.cache_path, job.detector, readonly=True) if job.cache_path and not job.rebuild else None
    cached = 0
    for path in images:
        hit = False
        if cache is not None:
            import os

            from ..images import file_identity

            try:
                hit = cache.get((os.path.abspath(path), *file_identity(path))) is not None
            except OSError:
                hit = False
        cached += hit
        out.write(f"{path}{'  (cached)' if hit else ''}\n")
    err = sys.stderr
    err.write(f"find-gcp: dry run: {len(images)} photo(s), {len(images) - cached} to process, {cached} cached; "
              f"dictionary {job.detector.dictionary}, preset {job.detector.preset}"
              + (f", {len(points)} control points" if points is not None else "") + "\n")
    for o in job.outputs:
        err.write(f"  would write {o.format} to {o.path or 'stdout'}\n")
    if job.camera is not None and job.camera.undistort_points:
        err.write(f"  pixel coordinates undistorted with {job.camera.path} (alpha {job.camera.alpha:g})\n")
    if points is not None and points.crs is not None:
        err.write("  GCP reads checked against the photos' GPS positions\n" if job.position_check else
                  "  GCP reads not checked against the photos' GPS positions (position_check is off)\n")
    for p in problems:
        err.write(f"  problem {p}\n")
    if not images:
        err.write(f"  {no_job_photos(job, skipped)}\n")
    return 0


def execute(job: Job, *, quiet: bool = False, stdout=None) -> int:
    """Run a job with a progress bar, print the summary, map problems under --strict to exit 1."""
    with progress_bar(wanted(quiet)) as progress:
        outcome = run_job(job, progress, stdout=stdout)
    if not quiet:
        print_summary(outcome.summary, sys.stderr, has_points=outcome.result.control_points is not None)
    problems = outcome.result.problems
    if job.strict and problems:
        print(f"find-gcp: {len(problems)} problem(s) and --strict: exit 1", file=sys.stderr)
        return 1
    return 0
