# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Exploring the headscan manipulator
#
# The NDT manipulator for the upper head of a VVER-1000 vessel: a rotary table (theta1), a
# horizontal linear axis (d2) and a three-joint IGUS arm on a column (theta3..theta5). The task
# (probe tip and probe-axis angle) has four coordinates; the redundant d2 is chosen so that the
# weak IGUS joints carry as little static torque as possible. This notebook walks through the
# model, the trajectory, the report's pointwise method and the whole-trajectory optimal control.
# Run it top to bottom; the last section changes one parameter and solves again.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Math, display

from ocp.base.scenario import load
from ocp.methods import optimal, pointwise
from ocp.methods.solution import measures
from ocp.model.poses import torques
from ocp.task import head
from ocp.task.planner import plan

ROOT = Path.cwd() if (Path.cwd() / "environment.toml").exists() else Path.cwd().parent
scenario = load(ROOT / "environment.toml")
print(scenario.source, "| payload", scenario.robot.payload_mass, "kg | force",
      scenario.task.force, "N")

# %% [markdown]
# ## The head and the penetrations
# The inner surface is the ellipsoidal cap z = d + b sqrt(1 - r^2/a^2); the camera gives the
# penetration centres in the x0-y0 plane (one sixth of the head), lifted onto the surface
# (report eq. 12-13). Arrows: the outward normals, along which the probe points.

# %%
pens = head.penetrations(scenario)
C = np.array([p.C for p in pens])
N = np.array([p.axis for p in pens])
fig = plt.figure(figsize=(7, 6))
ax = fig.add_subplot(projection="3d")
r = np.linspace(0, 0.999 * scenario.head.a, 30)
phi = np.linspace(0, np.pi / 3, 20)
R, PHI = np.meshgrid(r, phi)
ax.plot_wireframe(R * np.cos(PHI), R * np.sin(PHI), head.surface_height(scenario.head, R),
                  color="0.7", lw=0.4)
ax.scatter(*C.T, color="C3", s=25)
ax.quiver(*C.T, *N.T, length=0.15, color="C0")
for p in pens:
    ax.text(*p.C, f" {p.index}", fontsize=7)
ax.set_xlabel("x0 [m]")
ax.set_ylabel("y0 [m]")
ax.set_zlabel("z0 [m]")
ax.set_title("Penetrations on the head (one sector)")
plt.show()

# %% [markdown]
# ## The symbolic model
# Derived in SymPy from the DH table (this cell derives it again for display; the toolkit
# itself uses the committed generated code). The DGM (report eq. 5) and the k-form of the static
# torques (eq. 23), with F the force ON the end effector BY the head.

# %%
import sympy as sp  # noqa: E402

from symbolic import geometry  # noqa: E402
from symbolic import statics  # noqa: E402

X = geometry.dgm()
display(Math(r"\mathbf{X} = " + sp.latex(X)))
k = statics.k_coefficients()
for i, ki in enumerate(k, start=1):
    display(Math(rf"k_{i} = " + sp.latex(ki)))

# %% [markdown]
# ## The trajectory
# Straight moves between the penetrations with a trapezoidal speed profile (v_max, a_max), a
# dwell in contact at each; the contact force switches on and off there.

# %%
traj = plan(scenario)
print(f"{traj.samples} samples, dt = {traj.dt} s, {traj.duration:.1f} s, "
      f"{traj.contact.mean():.0%} in contact")
fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
axes[0].plot(traj.t, traj.X[:3].T)
axes[0].legend(["x", "y", "z"])
axes[0].set_ylabel("tip [m]")
axes[1].plot(traj.t, np.linalg.norm(traj.F, axis=0))
axes[1].set_ylabel("|F| [N]")
axes[1].set_xlabel("t [s]")
plt.show()

# %% [markdown]
# ## The report's pointwise method and the optimal control
# Pointwise (eq. 26): gradient projection sample by sample, no limits on the linear axis.
# OCP: the whole d2(t) at once, within the stroke, its speed and acceleration limits, the joint
# ranges and a reachability margin.

# %%
pw = pointwise.solve(traj, scenario)
oc = optimal.solve(traj, scenario)
rows = []
for sol in (pw, oc):
    m = measures(sol, traj, scenario)
    rows.append((sol.method, m["objective"], m["d2_max_speed"], m["d2_max_accel"],
                 m["within_limits"], m["wall_s"]))
print(f"{'method':<10} {'objective':>10} {'d2 speed':>9} {'d2 accel':>9} {'limits':>7} "
      f"{'wall [s]':>9}")
for name, J, v, a, ok, w in rows:
    print(f"{name:<10} {J:>10.2f} {v:>9.3f} {a:>9.3f} {str(ok):>7} {w:>9.3f}")

# %%
p = scenario.robot.params()
fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
axes[0].plot(traj.t, pw.d2, label="pointwise")
axes[0].plot(traj.t, oc.d2, label="ocp")
axes[0].set_ylabel("d2 [m]")
axes[0].legend()
for i, (a, name) in enumerate(zip(axes[1:], ("tau3", "tau4", "tau5"), strict=True)):
    a.plot(traj.t, torques(pw.Q, traj.F, p)[i], label="pointwise")
    a.plot(traj.t, torques(oc.Q, traj.F, p)[i], "--", label="ocp")
    a.set_ylabel(f"{name} [N m]")
axes[-1].set_xlabel("t [s]")
plt.show()

# %% [markdown]
# ## Head clearance against the criterion at one sample
# At a sample the task and the contact force are fixed, so the least clearance of joints 3-5
# from the head and the criterion are functions of d2 alone. Shaded: the valid d2 intervals of
# the statement with `limits.head_clearance = 0.08` m (edges found in C to 1e-9 m).

# %%
from ocp.methods.problem import statement  # noqa: E402
from ocp.model.poses import clearances, criterion, poses  # noqa: E402

limited = load(ROOT / "environment.toml", ["limits.head_clearance=0.08"])
k = int(np.argmin(clearances(oc.Q, p, scenario.head).min(axis=0)))  # the tightest sample
prob = statement(traj, limited, oc.branch)
d2 = np.linspace(*scenario.limits.d2, 600)
Xk, Fk = traj.X[:, k, None], traj.F[:, k, None]
Qk, c4 = poses(Xk, d2, oc.branch, p)
reach = np.abs(c4) <= 1
valid = prob.per_sample.intervals(traj.X[:, k], traj.F[:, k])
fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
a1.plot(d2[reach], clearances(Qk, p, scenario.head).min(axis=0)[reach])
a1.axhline(0.08, ls="-.", color="C1", label="limit 0.08 m")
a1.set_ylabel("least clearance [m]")
a2.plot(d2[reach], criterion(Qk, Fk, p)[reach])
a2.set_ylabel("tau3²+tau4²+tau5² [N² m²]")
for ax in (a1, a2):
    for n, (lo, hi) in enumerate(valid):
        ax.axvspan(lo, hi, color="C2", alpha=0.15, label="valid d2, limit 0.08 m" if n == 0
                   else None)
    ax.axvline(oc.d2[k], color="k", lw=0.8, label="OCP d2 (no limit)")
    ax.set_xlabel("d2 [m]")
a1.legend(fontsize=8)
fig.suptitle(f"{traj.describe(k)}")
plt.show()

# %% [markdown]
# ## Change one parameter and solve again
# Edit `CHANGE` (any scenario key, e.g. `"robot.payload_mass=3"`, `"task.force=40"`,
# `"robot.L1=1.3"`) and run the cell. A change the OCP cannot solve (`"robot.L1=1.1"`: the first
# penetration out of reach) prints why, and draws nothing for it.

# %%
CHANGE = "robot.payload_mass=3"
changed = load(ROOT / "environment.toml", [CHANGE])
traj2 = plan(changed)
oc2 = optimal.solve(traj2, changed)
if oc2.ok:
    m2 = measures(oc2, traj2, changed)
    print(f"{CHANGE}: ocp {oc2.status} on branch {list(oc2.branch)}, objective "
          f"{m2['objective']:.1f} N^2 m^2 s, peak |tau| = "
          f"{', '.join(f'{x:.2f}' for x in m2['peak_torque_Nm'])} N m")
else:  # no answer to measure or draw: the reason instead
    print(f"{CHANGE}: the OCP has no answer: {oc2.status}")
plt.figure(figsize=(10, 3))
plt.plot(traj.t, oc.d2, label="default")
if oc2.ok:
    plt.plot(traj2.t, oc2.d2, label=CHANGE)
plt.ylabel("d2 [m]")
plt.xlabel("t [s]")
plt.legend()
plt.show()
