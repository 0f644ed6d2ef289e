"""results/README.md, rendered from the committed outputs of `headscan solve`, `bench` and
`sweep` (summary.json, benchmark.json, sweep.csv): no number on the page is typed by hand."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from ocp.base.files import write_text

CASES = (("noload", "No load"), ("payload3kg", "Payload 3 kg"))

REPORT_POINTS = [
    ("Eq. 14 builds v from [1, 0, dz/dx]: normal or tangent?",
     "It is the meridian's tangent. The probe must point along the outward normal, so "
     "`task.probe_axis = \"normal\"` is the default. With the tangent as printed, the wrist sits "
     "outside the head and, with L1 = 1.2, penetrations 0 and 1 cannot be reached; `points` "
     "reports them as unreachable.",
     "tests/analysis/test_points.py::test_tangent_axis_makes_the_first_penetrations_unreachable"),
    ("The sign of f_{n+1} in eq. 21 against eq. 23",
     "For a force F ON the end effector, the recursion needs f_{n+1} = -F (the report writes "
     "+F_reac). The report's own k-form (eq. 23) is the -F result. The toolkit checks this "
     "against Pinocchio, and separately against the identity 'a downward push M g0 equals a "
     "payload M'.",
     "tests/model/test_model.py::test_force_sign_convention, test_static_torques_match_pinocchio, "
     "test_k_form_equals_recursion"),
    ("\"k3 sin s3\" in eq. 23",
     "Read as k3 s3. The recursion agrees with that reading to 1e-12.",
     "tests/model/test_model.py::test_k_form_equals_recursion"),
    ("Eq. 27 against eq. 19-20",
     "Eq. 27 (pseudo-inverse, no dJ/dt term; as printed it subtracts J X_dot, which does not even "
     "have matching sizes) gives rates that do not follow the chosen d2(t). The toolkit uses "
     "the augmented 5x5 system with dJ/dt, which matches finite differences of Q(t).",
     "tests/model/test_iik.py"),
    ("The task is physical: every IGM branch must realise it",
     "On branch i = 2 the table turns by pi and the arm's plane is reversed, so eq. 7-10 with "
     "alpha unchanged point the probe at the mirror image of v. The toolkit uses alpha_arm = "
     "-alpha on i = 2. Every branch then puts the tip at C with the probe along v.",
     "tests/model/test_igm.py::test_every_branch_realises_the_physical_task, "
     "test_report_branch2_mirrors_the_probe"),
    ("Joint ranges, stroke, axis speed and acceleration are not given",
     "Documented defaults in environment.toml (stroke [0, 1.5] m, 0.1 m/s, 0.1 m/s^2, IGUS ranges "
     "+-1.6/+-2.6/+-2.6 rad), all configurable. The OCP respects them and is checked on every "
     "sample.",
     "tests/methods/test_ocp.py::test_feasible_on_every_sample"),
    ("Eq. 9 in the English brief",
     "The brief's transcription flips the sign of the s4 term in s3. The report's printed eq. 9 "
     "is right, and the IGM round-trips to 1e-10.",
     "tests/model/test_igm.py::test_igm_inverts_dgm_on_the_origin_branch"),
    ("Eq. 22 projects on z_i",
     "Joint i turns about z_{i-1} (DH), so the torques project on z_{i-1}.",
     "tests/model/test_model.py::test_static_torques_match_pinocchio"),
]


def _f(x: Any, fmt: str = ".4g") -> str:
    return "-" if x is None else format(x, fmt)


def _methods_table(s: dict[str, Any]) -> list[str]:
    lim = s["limits"]
    out = [f"| method | objective [N² m² s] | max task error | d2 max speed [m/s] (limit "
           f"{lim['d2_speed']}) | d2 max accel [m/s²] (limit {lim['d2_accel']}) | within limits "
           f"| wall [s] | status | branch |", "|---|---|---|---|---|---|---|---|---|"]
    for name, m in s["methods"].items():
        if "objective" not in m:
            out.append(f"| {name} | - | - | - | - | no | {m['wall_s']:.3f} | {m['status']} | - |")
            continue
        out.append(f"| {name} | {m['objective']:.2f} | {m['max_task_error']:.1e} | "
                   f"{m['d2_max_speed']:.4g} | {m['d2_max_accel']:.4g} | "
                   f"{'yes' if m['within_limits'] else 'no'} | {m['wall_s']:.3f} | "
                   f"{m['status']} | {m['branch']} |")
    return out


def _case_section(root: Path, case: str, title: str) -> list[str]:
    s = json.loads((root / case / "summary.json").read_text())
    v = s.get("validation", {})
    pert, cert = v.get("perturbation", {}), v.get("certificate", {})
    dyn, sw = v.get("static_vs_dynamic", {}), v.get("contact_switches", {})
    lb = s.get("lower_bound", {})
    out = [f"## {title}", "",
           f"`headscan solve environment.toml --out results/{case}"
           + (" --set robot.payload_mass=3" if case == "payload3kg" else "") + "`: "
           f"{s['samples']} samples at dt = {s['dt']} s, {s['duration_s']:.2f} s, "
           f"{s['penetrations']} penetrations, {100 * s['contact_fraction']:.0f} % of the time in "
           f"contact.", ""]
    out += _methods_table(s)
    if lb.get("objective") is not None:
        outside = lb.get("outside_limits", [])
        above = ", ".join(f"{k} {v_:+.2f} %" + (" (outside those limits)" if k in outside else "")
                          for k, v_ in lb["percent_above"].items())
        out += ["", f"Lower bound: {lb['objective']:.2f} N² m² s, {lb['meaning']}. The methods "
                    f"against it: {above}."]
    if pert:
        same, allb = cert.get("same_branch", {}), cert.get("all_branches", {})
        out += ["", "Validation of the pointwise optimum (report section 5):", "",
                f"- Random perturbation (eq. 28, seed {pert['seed']}, {pert['draws_per_sample']} "
                f"draws of ±{pert['spread_m'] / 2} m per sample): "
                f"**{pert['samples_beaten']}** of {pert['samples']} samples where a perturbation "
                f"beats the optimum.",
                f"- Certificate on its own branch: {same.get('local_only_samples')} samples at a "
                f"local optimum only (largest gap {same.get('largest_gap', 0):.2e} N² m²). Over "
                f"all "
                f"branches, another branch is better at {allb.get('local_only_samples')} samples "
                f"(largest gap {allb.get('largest_gap', 0):.2f} N² m² at "
                f"{allb.get('largest_gap_at')}).",
                f"- At the contact switches the pointwise d2 jumps by up to "
                f"{1000 * sw.get('largest_step_at_switch_m', 0):.1f} mm in one sample (elsewhere "
                f"≤ {1000 * sw.get('largest_step_elsewhere_m', 0):.2f} mm); the iteration needs up "
                f"to {sw.get('iterations_at_switches_max')} steps there (median "
                f"{sw.get('iterations_elsewhere_median')} elsewhere).",
                f"- Static vs full inverse dynamics (v_max = {dyn.get('v_max')} m/s, a_max = "
                f"{dyn.get('a_max')} m/s²): largest difference "
                f"{dyn.get('largest_difference_Nm', 0):.3f} N m (at "
                f"{dyn.get('largest_difference_at')}, a d2 jump), "
                f"{dyn.get('largest_difference_away_from_switches_Nm', 0):.3f} N m "
                f"farther than {dyn.get('away_from_switches_window_s')} s from the switches, "
                f"against static torques up to {dyn.get('largest_static_torque_Nm', 0):.2f} N m."]
    figs = [("fig09_perturbation.png",
             "Fig. 9: the criterion at the optimum and at 100 perturbed d2."),
            ("fig10_torques_intuitive.png", "Fig. 10: torques and criterion, pointwise optimum "
             "against the intuitive d2 = r (eq. 29)."),
            ("fig11_d2.png", "Fig. 11: d2(t), pointwise against intuitive, with the stroke; "
             "below it, d2's speed against its limit."),
            ("fig12_static_vs_dynamic.png", "Fig. 12: static against full inverse-dynamics torques "
             "along the pointwise optimum."),
            ("ocp_d2.png",
             "d2(t) of the three methods with the limits: the OCP stays within them."),
            ("ocp_torques.png", "Torques and criterion of the three methods."),
            ("ocp_criterion.png", "Criterion over time with the per-sample lower bound.")]
    out += [""]
    for name, caption in figs:
        if (root / case / name).exists():
            out += [f"![{caption}]({case}/{name})", f"*{caption}*", ""]
    return out


#: The head-clearance study: (folder, objective), both with CLEARANCE_SET.
CLEARANCE_CASES = (("clearance", "integral"), ("clearance_peak", "peak"))
CLEARANCE_SET = "--set limits.head_clearance=0.08"


def _clearance_section(root: Path) -> list[str]:
    if not all((root / c / "summary.json").exists() for c, _ in CLEARANCE_CASES):
        return []
    base = json.loads((root / "noload" / "summary.json").read_text())["methods"]
    out = ["## Head clearance and peak torque", "",
           "The same inspection with `limits.head_clearance = 0.08` m: every joint centre of the "
           "IGUS arm (joints 3, 4, 5) stays 8 cm inside the head's surface, the half-width of an "
           "IGUS joint housing (about 0.1 m across) plus 3 cm. Solved with the integral "
           "objective and with the peak objective (`ocp.objective = \"peak\"`: the largest "
           "|tau_i| over the inspection).", "",
           "| run | method | criterion [N² m² s] | peak tau3, tau4, tau5 [N m] | least clearance "
           "[m] (joint, where) | outside the head | within all limits |",
           "|---|---|---|---|---|---|---|"]
    runs = {}
    for case, objective in CLEARANCE_CASES:
        s = json.loads((root / case / "summary.json").read_text())
        runs[objective] = s["methods"]
        cmd = f"`headscan solve environment.toml --out results/{case} {CLEARANCE_SET}" + (
            " --set ocp.objective='peak'`" if objective == "peak" else "`")
        for name, m in s["methods"].items():
            if "objective" not in m:
                out.append(f"| {cmd} | {name} | - | - | - | - | {m['status']} |")
                continue
            peaks = ", ".join(f"{x:.2f}" for x in m["peak_torque_Nm"])
            out.append(f"| {cmd} | {name} | {m['objective']:.1f} | {peaks} | "
                       f"{m['min_clearance_m']:.3f} (joint {m['min_clearance_joint']}, "
                       f"{m['min_clearance_at']}) | {'yes' if m['outside_head'] else 'no'} | "
                       f"{'yes' if m['within_limits'] else 'no'} |")
    words = []
    integral, peak = runs["integral"], runs["peak"]
    for name in ("intuitive", "pointwise"):
        m = integral.get(name, {})
        if "min_clearance_m" in m:
            where = "outside the head" if m["outside_head"] else "inside the head"
            words.append(f"the report's {name} choice brings joint {m['min_clearance_joint']} to "
                         f"{m['min_clearance_m']:.3f} m ({where}, at {m['min_clearance_at']})")
    o, o0, op = integral.get("ocp", {}), base.get("ocp", {}), peak.get("ocp", {})
    if "objective" in o and "objective" in o0:
        words.append(f"the OCP keeps at least {o['min_clearance_m']:.3f} m, and the clearance "
                     f"costs {100 * (o['objective'] / o0['objective'] - 1):+.2f} % in criterion "
                     f"against the OCP without it (least clearance there "
                     f"{o0['min_clearance_m']:.3f} m)")
    if "objective" in o and "objective" in op:
        pb = json.loads((root / "clearance_peak" / "summary.json").read_text()).get(
            "peak_lower_bound", {})
        words.append(f"the peak objective takes the largest torque from "
                     f"{max(o['peak_torque_Nm']):.4f} to {max(op['peak_torque_Nm']):.4f} N m at "
                     f"{100 * (op['objective'] / o['objective'] - 1):+.0f} % criterion"
                     + (f"; no trajectory within the per-sample limits can go below "
                        f"{pb['peak_over_rating']:.4f} {pb.get('unit', 'N m')}, the per-sample "
                        f"bound (one sample where every d2 within them, on every branch, loads "
                        f"a joint that much)" if "peak_over_rating" in pb else ""))
    if words:
        out += ["", "Reading: " + "; ".join(words) + "."]
    for case, _ in CLEARANCE_CASES:
        for name, caption in (("clearance.png", "least clearance of joints 3-5 over time"),
                              ("peak_torques.png", "peak torque per joint")):
            if (root / case / name).exists():
                out += ["", f"![{case}: {caption}]({case}/{name})", f"*{case}: {caption}.*"]
    return [*out, ""]


def _targets_table(targets: dict[str, dict]) -> list[str]:
    """The speed targets of benchmark.json: what, measured value (with the range of a ratio
    over its rounds, where it has them), limit, met."""
    if not targets:
        return []
    out = ["", "Speed targets, each measured in the run above (a ratio of medians of "
           "alternated rounds shows, in brackets, its least and largest value in one round):",
           "", "| target | measured | limit | met |", "|---|---|---|---|"]
    for t in targets.values():
        unit = f" {t['unit']}" if t["unit"] not in ("", "ratio", "bool", "relative") else ""
        fmt = ".1e" if t["unit"] == "relative" else ".3g"
        what = t["what"].replace("|", "\\|")
        r = t.get("rounds")
        spread = f" [{r['least']:.3g}-{r['largest']:.3g}]" if r else ""
        out.append(f"| {what} | {_f(t['value'], fmt)}{unit}{spread} | "
                   f"{'≤' if t['at_most'] else '≥'} {t['limit']:g}{unit} | "
                   f"{'yes' if t['met'] else '**no**'} |")
    return out


def _bench_section(root: Path) -> list[str]:
    path = root / "benchmark.json"
    if not path.exists():
        return ["## Benchmark", "", "Not run yet: `headscan bench`.", ""]
    b = json.loads(path.read_text())
    r = b["pointwise_vs_ocp"]
    rp = b.get("pointwise_vs_ocp_payload_3kg", {})
    fh, sc = b.get("full_head", {}), b.get("scaling", {})
    m = b["machine"]
    out = ["## Benchmark", "",
           f"`{b['command']}` on {m['cpus']} cores ({m['machine']}, Python {m['python']}, load "
           f"{m['load_avg_1min']:.2f} at the start, {m['date']}). All wall times are medians of "
           f"repeated runs in the same process; the compiled libraries were built beforehand "
           f"({b['warm_up']['compile_c_libraries_s']:.2f} s once).", "",
           "| default scenario | pointwise (eq. 26, C) | OCP | ratio OCP / pointwise |",
           "|---|---|---|---|",
           f"| objective [N² m² s] | {r['pointwise']['objective']:.2f} | "
           f"{r['ocp']['objective']:.2f} | {r['ratios']['ocp_objective_over_pointwise']:.5f} |",
           f"| within all limits | {r['pointwise']['within_limits']} (speed ×"
           f"{r['pointwise']['speed_over_limit_ratio']:.1f}, accel ×"
           f"{r['pointwise']['accel_over_limit_ratio']:.0f} the limit) | "
           f"{r['ocp']['within_limits']} | |",
           f"| wall time [s] | {r['pointwise']['wall_s_median']:.3f} (k0 = "
           f"{r['pointwise']['k0']}); {r['pointwise_tuned_k0']['wall_s_median']:.3f} at its best "
           f"k0 = {r['pointwise_tuned_k0']['k0']} | {r['ocp']['wall_s_median']:.3f} (auto, "
           f"{len(r['ocp']['branches'] or {})} branches tried); "
           f"{r['ocp']['fixed_branch_wall_s_median']:.3f} on branch {r['ocp']['branch']} | "
           f"{r['ratios']['ocp_wall_over_pointwise_wall']:.2f} |",
           *([f"| wall time, OCP with IPOPT as the solver [s] | | "
              f"{ref['wall_s_median']:.3f} ({ref['nlp_iterations']} iterations; the interior "
              f"point: {r['ocp']['nlp_iterations']}) | "
              f"{ref['wall_s_median'] / r['pointwise']['wall_s_median']:.2f} |"]
             if (ref := r['ocp'].get('ipopt_reference')) else []),
           *([f"| wall time, OCP with the interior point's loop in NumPy, not C [s] | | "
              f"{npl['wall_s_median']:.3f} ({npl['nlp_iterations']} iterations; C takes "
              f"{npl['c_over_numpy']:.2f} of it) | "
              f"{npl['wall_s_median'] / r['pointwise']['wall_s_median']:.2f} |"]
             if (npl := r['ocp'].get('numpy_loop')) else []),
           *([f"| wall time, OCP on one thread ({one['meaning']}) [s] | | "
              f"{one['wall_s_median']:.3f} (the same d2: {one['same_d2']}) | "
              f"{r['ratios']['ocp_one_thread_wall_over_pointwise_wall']:.2f} |"]
             if (one := r['ocp'].get('one_thread')) else []),
           f"| above the lower bound {r['lower_bound']['objective']:.2f} | "
           f"{r['lower_bound']['percent_above']['pointwise']:+.2f} % | "
           f"{r['lower_bound']['percent_above']['ocp']:+.2f} % | |"]
    if rp:
        pw = rp["pointwise"]
        out += [f"| 3 kg payload: objective | {pw['objective']:.2f} (branch "
                f"{pw.get('branch', '?')}, limits "
                f"{'met' if pw['within_limits'] else 'violated'}) | "
                f"{rp['ocp']['objective']:.2f} (branch {rp['ocp']['branch']}) | "
                f"{rp['ratios']['ocp_objective_over_pointwise']:.4f} |"]
    t = r["targets"]
    out += ["", "Targets: OCP within all limits: "
            f"**{t['ocp_within_limits']}**; objective at most 5 % above pointwise: "
            f"**{t['ocp_objective_at_most_5_percent_above_pointwise']}**; OCP wall at most 1 s: "
            f"**{t['ocp_wall_at_most_1_s']}**; OCP wall at most the pointwise iteration's: "
            f"**{t['ocp_wall_at_most_pointwise_wall']}**."]
    out += _targets_table(b.get("targets", {}))
    if "wall_s_median" in fh:
        out += ["", f"Full head ({fh['penetrations']} penetrations, {fh['samples']} samples): OCP "
                    f"{fh['wall_s_median']:.2f} s, peak memory {fh['peak_rss_mb_max']:.0f} MB "
                    f"(issue 4's targets 10 s, 2 GB: {fh['targets']['wall_at_most_10_s']}, "
                    f"{fh['targets']['peak_memory_at_most_2_gb']}; issue 13's, 1 s, is in the "
                    f"targets table above)."]
    if sc.get("rows"):
        rows = " · ".join(f"{x['samples']} samples: {_f(x['wall_s_median'], '.2f')} s"
                          for x in sc["rows"])
        pair = ", ".join(f"{e:.2f}" for e in sc.get("pairwise_exponents", []))
        out += ["", f"Scaling (dt varied): {rows}. Exponent from a fit over all sizes "
                    f"{_f(sc['fitted_exponent'], '.2f')}, between successive sizes {pair}; the "
                    f"last step, {_f(sc.get('largest_step_exponent'), '.2f')}, is judged "
                    f"(issue 4's target, at most 1.2: {sc['target_exponent_at_most_1_2']}; "
                    f"issue 13's, at most 1.05, is in the targets table above), since fixed "
                    f"costs dominate the smallest size."]
    bd = b.get("bounds", {})
    if "default" in bd:
        def pair(x: dict) -> str:
            return (f"{x['lower_bound_wall_s_median']:.2f} s for the lower bound, "
                    f"{x['iteration_minimum_wall_s_median']:.2f} s for the certificate's minimum")
        out += ["", f"Per-sample global searches (one thread each; `headscan solve` runs them "
                    f"beside the methods): {pair(bd['default'])} on the default scenario; with "
                    f"limits.head_clearance, {pair(bd['clearance'])}."]
    c = b.get("c_library", {})
    if "c" in c:
        cc = c["c"]
        out += ["", "Generated C library, ns per call, median of runs:", "",
                "| function | C (-O2) | CasADi Function from Python | ratio |", "|---|---|---|---|"]
        py = c.get("casadi_python", {})
        for name in ("dgm", "jacobian", "static_torques", "pointwise_step"):
            p_ = py.get(name, {}).get("ns_per_call")
            out.append(f"| {name} | {cc[name]['ns_per_call']:.1f} | {_f(p_, '.0f')} | "
                       f"{_f(p_ / cc[name]['ns_per_call'] if p_ else None, '.0f')} |")
        out += ["", f"All four together: {cc['all_four_sum_ns_per_pose']:.0f} ns per pose "
                    f"(target 300: {cc['within_target']})."]
        pin_ = c.get("pinocchio_python", {})
        if pin_.get("status") == "ok":
            ns = pin_["static_torques"]["ns_per_call"]
            out += [f"Pinocchio's Python API for the static torques: {ns:.0f} ns per call "
                    f"({ns / cc['static_torques']['ns_per_call']:.0f}× the generated C)."]
        tr = c.get("pointwise_trajectory", {})
        if tr:
            out += [f"The report's iteration over the whole default trajectory ("
                    f"{tr.get('steps_total')} steps): {_f(tr.get('c_driven_wall_s'), '.3f')} s "
                    f"driven from C, {_f(tr.get('python_driven_wall_s'), '.1f')} s driven from "
                    f"Python; the OCP takes {r['ocp']['wall_s_median']:.3f} s."]
    sw = b.get("sweep", {})
    if "speedup" in sw:
        rounds = sw.get("speedup_rounds") or [sw["speedup"]]
        how = (f"; medians of {len(rounds)} alternated rounds, speed-up {min(rounds):.2f} to "
               f"{max(rounds):.2f} by round" if len(rounds) > 1 else "")
        parts = (f"Design-study sweep ({sw['cases']} cases, {', '.join(sw['params'])}):",
                 f"{sw['serial_s']:.1f} s solved one after another in one process (the same",
                 "sweep without a cluster: the same checks, journal, CSV and figure),",
                 f"{sw['local_cluster_s']:.1f} s on a Dask LocalCluster with {sw['workers']}",
                 f"workers (start-up included{how}): speed-up {sw['speedup']:.2f}, same",
                 f"results: {sw['same_results']}.")
        if "serial_one_thread_s" in sw:
            parts += ("Solved one after another on one thread each (HEADSCAN_THREADS=1, as a",
                      f"worker solves them): {sw['serial_one_thread_s']:.1f} s, speed-up",
                      f"{sw['speedup_over_one_thread_serial']:.2f}.")
        ceil = sw.get("machine_ceiling")
        if ceil:
            parts += ("The same number of copies of a fixed CPU-bound kernel, run at once, take",
                      f"{ceil['together_s'] / ceil['alone_s']:.2f}x as long as one alone: this",
                      f"machine's ceiling for {ceil['workers']} workers is a speed-up of",
                      f"{ceil['speedup_ceiling']:.2f}, and the sweep reaches",
                      f"{100 * sw['speedup_over_ceiling']:.0f} % of it.")
        walls = sw.get("case_wall_s_sum", {})
        if "serial_one_thread" in walls:
            parts += ("The cases themselves took",
                      f"{walls['local_cluster'] / walls['serial_one_thread']:.2f}x as long on",
                      "the cluster as one after another on one thread each: at that pace the",
                      f"ceiling for this work is {sw['same_work_ceiling']:.2f}.")
        if "ceiling_over_serial" in sw:
            parts += (f"The serial run's cases took {walls['serial']:.1f} s (on one thread",
                      f"each {walls['serial_one_thread']:.1f} s), its own work besides them",
                      f"(checks, journal, CSV and figure) {sw['parent_s']:.2f} s, which the",
                      "cluster's parent does too: a cluster that cost nothing more, its cases",
                      "split evenly at the pace they kept on it, would be",
                      f"{sw['ceiling_over_serial']:.2f}x faster than the serial run.")
        dd = sw.get("dask_defaults")
        if dd:
            parts += ("With Dask's default worker settings instead of the sweep's (sweep.QUIET),",
                      f"alternated with them, the cluster took {dd['local_cluster_s']:.1f} s",
                      f"(ours {dd['quiet_over_defaults_wall']:.2f} of it; the cases' walls",
                      f"{dd['quiet_over_defaults_case_walls']:.2f}).")
        out += ["", " ".join(parts)]
    nb = b.get("notebook", {})
    if "wall_s" in nb:
        out += ["", f"The notebook (notebooks/explore.ipynb) runs top to bottom in "
                    f"{nb['wall_s']:.1f} s (target 120 s: {nb['target_at_most_120_s']})."]
    out += [""]
    return out


def _sweep_section(root: Path) -> list[str]:
    path = root / "sweep" / "sweep.csv"
    if not path.exists():
        return []
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    out = ["## Design study: column height and payload", "",
           "`headscan sweep environment.toml --param robot.L1=1.0:1.4:9 --param "
           "robot.payload_mass=0,1.5,3 --out results/sweep`", "",
           "![OCP objective and peak torque against L1](sweep/sweep.png)", "",
           "*OCP objective and peak IGUS torque against the column height L1, one line per "
           "payload.*",
           ""]
    words = []
    for mass in sorted({r["robot.payload_mass"] for r in rows}, key=float):
        grp = [r for r in rows if r["robot.payload_mass"] == mass and r["ok"] == "True"]
        bad = [r["robot.L1"] for r in rows if r["robot.payload_mass"] == mass
               and r["ok"] != "True"]
        if not grp:
            continue
        best = min(grp, key=lambda r: float(r["objective"]))
        ref = next((r for r in grp if abs(float(r["robot.L1"]) - 1.2) < 1e-9), None)
        gain = (1 - float(best["objective"]) / float(ref["objective"])) * 100 if ref else None
        peak = max(float(best[f"peak_tau{i}"]) for i in (3, 4, 5))
        words.append(
            f"with a {float(mass):g} kg payload the lowest criterion is at L1 = "
            f"{float(best['robot.L1']):g} m ({float(best['objective']):.0f} N² m² s, peak "
            f"{peak:.2f} N m"
            + (f"; {gain:.1f} % below L1 = 1.2 m" if gain is not None else "") + ")"
            + (f", and L1 = {', '.join(bad)} m has no OCP solution (infeasible or not "
               f"solved)" if bad else ""))
    if words:
        out += ["Reading: " + "; ".join(words) + ". A lower column puts the shoulder (joint 3, "
                "at z = L1) farther below the head, whose penetrations lie above it, so the arm "
                "reaches farther up. Below the best height the innermost penetrations, the "
                "highest, leave the arm's reach within the joint ranges and the reach margin. "
                "The optimum sits at the lowest column that still reaches every penetration.",
                ""]
    return out


def render(root: Path) -> str:
    """The whole results page from the files under ``root`` (results/)."""
    out = ["# Results", "",
           "Generated by `python -m ocp.outputs.report results` from the JSON and CSV files next "
           "to this page (`make results` regenerates everything). Every number comes from those "
           "files.",
           ""]
    for case, title in CASES:
        if (root / case / "summary.json").exists():
            out += _case_section(root, case, title)
    if (root / "view.png").exists():
        out += ["## The manipulator in the head", "",
                "![3D view at four instants](view.png)", "",
                "*`headscan view`: the OCP solution at four instants, drawn from the model's DH "
                "frames.*", "",
                "Animation of the whole inspection (OCP solution, 5× real time): "
                "[inspection.gif](inspection.gif)", ""]
    out += _clearance_section(root)
    out += _bench_section(root)
    out += _sweep_section(root)
    out += ["## Points of the report that were wrong or open", "",
            "| point | what the toolkit does | test |", "|---|---|---|"]
    out += [f"| {a} | {b} | `{c}` |" for a, b, c in REPORT_POINTS]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    import sys

    root = Path((argv or sys.argv[1:] or ["results"])[0])
    text = render(root)
    write_text(root / "README.md", text)
    print(root / "README.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
