"""`compare` (random cases, the paper, the disturbance sweep, folders of worlds), `contacts` and `matrix`."""

from __future__ import annotations

from pathlib import Path

from fepf_pymunk.cli.options import (
    build_controller,
    check_seed,
    check_workers,
    comma_list,
    controller_names,
    mapper_for,
)
from fepf_pymunk.util.errors import InputError


def _cmd_compare(args) -> int:
    from fepf_pymunk import fly, summarize
    from fepf_pymunk.evaluation.compare import PAPER, run_compare
    from fepf_pymunk.evaluation.report import write_report
    from fepf_pymunk.util import atomic
    from fepf_pymunk.world.paperworlds import shapes_world
    atomic.check_target(args.out, "--out", folder=True)
    check_workers(args.workers, args.out)
    check_seed(args.seed, args.out)
    if args.paper:
        controllers, uavs, cases, seed = list(PAPER.controllers), list(PAPER.uavs), PAPER.cases, PAPER.seed
    else:
        controllers = comma_list(args.controllers)
        try:
            uavs = [int(n) for n in comma_list(args.uavs)]
        except ValueError:
            raise InputError(args.out, "--uavs", f"must be comma-separated whole numbers, got {args.uavs!r}") from None
        cases, seed = args.cases, args.seed
    if not uavs or min(uavs) < 1:
        raise InputError(args.out, "--uavs", f"needs UAV counts of at least 1, got {args.uavs!r}")
    if cases < 1:
        raise InputError(args.out, "--cases", f"must be at least 1, got {cases}")
    controllers = controller_names(",".join(controllers), args.out, "--controllers", "both" if args.shield else None)
    out = Path(args.out)
    if args.worlds is not None:
        return _compare_worlds(args, controllers, out)
    if args.routes is not None:
        raise InputError(args.out, "--routes", "flies the worlds of --worlds routed and not: give --worlds DIR")
    if args.disturbance is not None:
        return _sweep(args, controllers, uavs, cases, seed, out)
    mapper = mapper_for(args.workers, args.dask_scheduler, args.out)
    try:
        rows = run_compare(controllers, uavs, cases, seed, out, mapper, progress=not args.quiet)
    finally:
        mapper.close()
    world = shapes_world()
    shapes = {c: summarize(fly(world, build_controller(c, world))) for c in controllers}
    command = ("python -m fepf_pymunk compare --paper" if args.paper else
               f"python -m fepf_pymunk compare --controllers {','.join(controllers)} --uavs "
               f"{','.join(map(str, uavs))} --cases {cases} --seed {seed}") + f" --out {args.out}"
    write_report(rows, controllers, out, shapes, command)
    print(f"wrote {out / 'cases.csv'} ({len(rows)} flights) and {out / 'report.md'}")
    return 0


def _compare_worlds(args, controllers, out) -> int:
    """compare --worlds DIR: every world of a folder, every controller, routed and not (worldset.py)."""
    from fepf_pymunk.evaluation.worldset import ROUTES, run_worlds, world_files, write_report
    if args.paper or args.disturbance is not None:
        raise InputError(args.out, "--paper" if args.paper else "--disturbance",
                         "compares the paper's random cases; --worlds flies a folder of world files instead")
    routes = comma_list(args.routes or ",".join(ROUTES))
    bad = [r for r in routes if r not in ROUTES]
    if not routes or bad:
        raise InputError(args.out, "--routes", f"routes are {', '.join(ROUTES)}, got {args.routes!r}")
    files = world_files(args.worlds)
    from fepf_pymunk import load_world
    for f in files:   # every file is checked before anything flies
        load_world(f)
    mapper = mapper_for(args.workers, args.dask_scheduler, args.out)
    try:
        flights, bounds = run_worlds(files, controllers, routes, out, mapper, progress=not args.quiet)
    finally:
        mapper.close()
    command = (f"python -m fepf_pymunk compare --worlds {args.worlds} --controllers {','.join(controllers)} "
               f"--routes {','.join(routes)} --out {args.out}")
    write_report(flights, bounds, controllers, routes, out, command)
    print(f"wrote {out / 'flights.csv'} ({len(flights)} flights), {out / 'worlds.csv'} and {out / 'report.md'}")
    return 0


def _sweep(args, controllers, uavs, cases, seed, out) -> int:
    """compare --disturbance: the robustness sweep (fepf_pymunk/evaluation/sweep.py)."""
    from fepf_pymunk import LEVELS
    from fepf_pymunk.evaluation.sweep import CSV_NAME, run_sweep, write_report
    levels = comma_list(args.disturbance)
    bad = [lv for lv in levels if lv not in LEVELS]
    if not levels or bad:
        raise InputError(args.out, "--disturbance", f"levels are {', '.join(LEVELS)}, got {args.disturbance!r}")
    if args.paper:
        raise InputError(args.out, "--disturbance", "the paper's protocol is calm: give --controllers, --uavs, "
                                                    "--cases instead of --paper")
    mapper = mapper_for(args.workers, args.dask_scheduler, args.out)
    try:
        rows = run_sweep(levels, controllers, uavs, cases, seed, out, mapper, progress=not args.quiet)
    finally:
        mapper.close()
    command = (f"python -m fepf_pymunk compare --disturbance {','.join(levels)} --controllers {','.join(controllers)} "
               f"--uavs {','.join(map(str, uavs))} --cases {cases} --seed {seed} --out {args.out}")
    write_report(rows, levels, controllers, out, command)
    print(f"wrote {out / CSV_NAME} ({len(rows)} flights) and {out / 'robustness.md'}")
    return 0


def _cmd_contacts(args) -> int:
    from fepf_pymunk.evaluation.campaign import Case, campaign_seed, case_contacts, case_contacts_page
    from fepf_pymunk.evaluation.compare import case_path, read_rows
    from fepf_pymunk.evaluation.contacts import summary, write_rows
    from fepf_pymunk.util import atomic
    atomic.check_target(args.out, "--out", suffixes=(".csv",))
    atomic.check_target(args.html, "--html", folder=True)
    check_workers(args.workers, args.out)
    folder = Path(args.folder)
    csv_path = folder / "cases.csv"
    if not csv_path.is_file():
        raise InputError(str(csv_path), "cases.csv", "no comparison here: run `compare --out` into this folder first")
    wanted = controller_names(args.controllers, str(csv_path), "--controllers")
    rows = [r for r in read_rows(csv_path) if r["controller"] in wanted and r["contacts"] > 0]
    tasks = [Case(r["controller"], r["uavs"], r["case"], campaign_seed(r["seed"], r["uavs"], r["case"]),
                  str(case_path(folder, r["uavs"], r["case"]))) for r in rows]   # the campaign's seed, as flown
    mapper = mapper_for(args.workers, None, args.out)
    try:
        if args.html:   # a replay page per contact case, opened a second before its first contact
            Path(args.html).mkdir(parents=True, exist_ok=True)
            pages = [Path(args.html) / page_name(t) for t in tasks]
            found = [row for batch in mapper(case_contacts_page, list(zip(tasks, pages))) for row in batch]
            found = [{k: v for k, v in r.items() if k != "page"} for r in found]
            _index(Path(args.html), tasks, pages)
            _link_report(folder, tasks, pages)
        else:
            found = [row for batch in mapper(case_contacts, tasks) for row in batch]
    finally:
        mapper.close()
    write_rows(Path(args.out), found)
    print(summary(found))
    print(f"wrote {args.out} ({len(found)} contacts in {len(tasks)} flights)")
    return 0


def page_name(task) -> str:
    """A contact case's page: named by its controller (made a safe file name: a name is no
    path), UAV count and case."""
    from fepf_pymunk.util.text import file_stem
    return f"{file_stem(task.controller)}-uav{task.uavs:02d}-case{task.case:03d}.html"


INDEX_POLICY = ("default-src 'none'; base-uri 'none'; form-action 'none'; require-trusted-types-for 'script'; "
                "trusted-types 'none'")   # no script, no style, nothing fetched: links only


def _index(folder: Path, tasks: list, pages: list[Path]) -> None:
    """DIR/index.html: a link to each contact case's page (names escaped: text, never markup)."""
    from html import escape
    from urllib.parse import quote

    from fepf_pymunk.util import atomic
    links = "".join(f'<li><a href="{escape(quote(p.name))}">{escape(t.controller)}, {t.uavs} UAVs, '
                    f'case {t.case}</a></li>' for t, p in zip(tasks, pages))
    atomic.write_text(folder / "index.html", f"<!doctype html><meta charset=\"utf-8\">"
                                             f"<meta http-equiv=\"Content-Security-Policy\" content=\"{INDEX_POLICY}\">"
                                             f"<title>contact cases</title><h1>Contact cases</h1><ul>{links}</ul>\n")


def _link_report(folder: Path, tasks: list, pages: list[Path]) -> None:
    """The comparison's report.md links each contact case's page (its section replaced on a rerun)."""
    import os
    from urllib.parse import quote

    from fepf_pymunk.util import atomic
    from fepf_pymunk.util.text import md
    report = folder / "report.md"
    if not report.is_file():
        return
    head = "## Contact cases, replayed"
    text = report.read_text(encoding="utf-8").split("\n" + head + "\n")[0].rstrip("\n")
    links = [f"- [{md(t.controller)}, {t.uavs} UAVs, case {t.case}]"
             f"({quote(Path(os.path.relpath(p, folder)).as_posix())})" for t, p in zip(tasks, pages)]
    atomic.write_text(report, text + "\n\n" + head + "\n\n" + "\n".join(links) + "\n")


def _cmd_matrix(args) -> int:
    from fepf_pymunk import load_world
    from fepf_pymunk.evaluation.matrix import fly_matrix, markdown
    from fepf_pymunk.util import atomic
    atomic.check_target(args.out, "--out")
    worlds = [load_world(p) for p in args.worlds]
    names = controller_names(args.controllers, args.worlds[0], "--controllers")
    rows = fly_matrix(worlds, names)
    command = "python -m fepf_pymunk matrix " + " ".join(
        [*args.worlds, "--controllers", args.controllers, "--title", repr(args.title)]
        + (["--out", args.out] if args.out else []))
    text = markdown(rows, names, args.title, command)
    if args.out:
        atomic.write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def add_parsers(sub) -> None:
    """Register `compare`, `contacts`, `matrix`."""
    cmp_ = sub.add_parser("compare", help="fly many random cases with several controllers (Sec. 4.1.2)")
    cmp_.add_argument("--controllers", default="epf,fepf1,fepf2,apf,orca")
    cmp_.add_argument("--uavs", default="4,6,8,10,12,14", help="UAV counts, comma-separated")
    cmp_.add_argument("--cases", type=int, default=100, help="cases per UAV count")
    cmp_.add_argument("--seed", type=int, default=0)
    cmp_.add_argument("--workers", type=int, default=None, help="worker processes (default: the number of cores)")
    cmp_.add_argument("--dask-scheduler", metavar="ADDRESS", help="fly on a dask.distributed cluster")
    cmp_.add_argument("--paper", action="store_true",
                      help="exactly the paper's protocol: epf-paper,fepf1-nocrowd,fepf2 x 4..14 UAVs x 100 cases, "
                           "seed 0")
    cmp_.add_argument("--disturbance", metavar="LEVELS",
                      help="the robustness sweep: fly every case at each named level (calm, light, moderate, "
                           "severe, extreme; docs/robustness.md) into DIR/robustness.csv and robustness.md")
    cmp_.add_argument("--worlds", metavar="DIR", help="fly every world file of a folder instead of random cases "
                                                     "(report per layout against each world's lower bounds)")
    cmp_.add_argument("--routes", metavar="auto,none", help="with --worlds: fly routed, not routed, or both (default)")
    cmp_.add_argument("--shield", action="store_true",
                      help="fly every controller also with the safety filter (NAME+shield beside NAME; "
                           "docs/safety.md), the random cases, --paper, --disturbance and --worlds alike")
    cmp_.add_argument("--out", required=True, metavar="DIR")
    cmp_.add_argument("--quiet", action="store_true")
    cmp_.set_defaults(func=_cmd_compare)

    con = sub.add_parser("contacts", help="re-fly a comparison's flights with contacts and classify every contact")
    con.add_argument("folder", metavar="DIR", help="a compare --out folder (cases.csv and cases/)")
    con.add_argument("--controllers", default="fepf1,fepf2")
    con.add_argument("--workers", type=int, default=None)
    con.add_argument("--out", required=True, metavar="FILE.csv")
    con.add_argument("--html", metavar="DIR", help="also a replay page per contact case (and DIR/index.html), opened "
                                                   "a second before its first contact, the touching UAV followed")
    con.set_defaults(func=_cmd_contacts)

    mat = sub.add_parser("matrix", help="fly worlds with several controllers and tabulate who arrives")
    mat.add_argument("worlds", nargs="+", metavar="WORLD")
    mat.add_argument("--controllers", default="apf,epf,fepf")
    mat.add_argument("--title", default="Which controller reaches which case")
    mat.add_argument("--out", metavar="FILE.md")
    mat.set_defaults(func=_cmd_matrix)
