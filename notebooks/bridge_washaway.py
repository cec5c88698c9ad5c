# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Is the deck washed away, and how does that depend on the inflow?
#
# Span 8 of the Utatsu Bridge (Minamisanriku, lost in 2011) in a 2D vertical slice through its deck: the
# seed's case of a water body 15 m high moving at 10 m/s, with the water that passes the reservoir's front
# (30 m) kept entering at 10 m/s. The deck is one rigid body of reinforced concrete (2450 kg/m³) resting on
# bearing pads on its pier, pushed by the water (stabilized ISPH) and held by Hertz contact.
#
# The notebook
#
# 1. runs the scene at a coarse particle spacing and plots what happens to the deck: displacement, rotation
#    and the water's force against time, and snapshots of the water and the deck;
# 2. takes the derivative of the deck's horizontal displacement with respect to the inflow velocity with
#    `jax.jvp` through the particle stage, and checks it against a central finite difference.
#
# At the sizes below it takes about 75 s of CPU time (one to two minutes on two cores, longer on a shared
# machine). The same scene at a finer spacing and for the seed's full 3.5 s is
# `python -m experiments.utatsu_bridge --mode seed --spacing 0.5`.
#
# *Source.* This notebook is kept as the jupytext file `notebooks/bridge_washaway.py` (percent format) next
# to `notebooks/bridge_washaway.ipynb`. Edit the `.py`, then regenerate the notebook, without outputs, with
# `.venv/bin/jupytext --to ipynb notebooks/bridge_washaway.py`; `tests/experiments/test_notebooks.py` checks
# that the two agree and executes the `.ipynb`.

# %%
import dataclasses
import json
import os
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from coupling.bridge_scenes import seed_scene
from coupling.interface import constant_inflow
from coupling.pipeline import deck_observer, run_stage, stage_runner
from coupling.run import print_summary, run
from coupling.stage import WaterBody, build_stage
from sphjax import BODY, FLUID
from sphjax.io import read_snapshots

# %matplotlib inline

# %% [markdown]
# ## Sizes
#
# `SPACING` is the particle spacing (m) of the structure stage around the deck, `DURATION` the simulated
# time (s) of the run in part 1. Part 2 differentiates the first `DERIVATIVE_DURATION` seconds: the water
# reaches the deck at about 0.4 s, so this is the first impact. Outputs (HDF5 with XDMF for ParaView, PNG
# plots) go to `OUT`.

# %%
SPACING = 1.0  # m; the seed's reference run used 0.06 m, `make run` uses 0.5 m
DURATION = 2.5  # s; the seed ran 3.5 s
DERIVATIVE_DURATION = 0.8  # s
VELOCITY = 10.0  # m/s, the seed's inflow velocity
OUT = Path(os.environ.get("BRIDGE_WASHAWAY_OUT", "output/bridge_washaway"))

# %% [markdown]
# ## 1. The run
#
# `seed_scene` is the seed's case as a scene config (the same as `scenes/utatsu_seed_2d.toml`); `run`
# builds the structure stage from it, runs it in checked chunks (a neighbour-list overflow grows the lists,
# a failed pressure or body solve stops the run with an error), writes the outputs and returns a `RunResult`:
# the summary, the stage chain, the deck's time series and the files written.

# %%
scene = seed_scene(SPACING, velocity=VELOCITY, duration=DURATION)
began = time.perf_counter()
outcome = run(scene, OUT, mode="seed")
result, chain, series = outcome.summary, outcome.chain, outcome.series
print_summary(result)
print(f"(run in {time.perf_counter() - began:.0f} s, outputs in {OUT})")

# %% [markdown]
# The deck's series: `time` (s), `displacement` of its centre from where it started (m, x landward, z up),
# `rotation_deg` (anticlockwise +, so a deck tipped landward turns negative), the water's force on it
# `fluid_force` (N per metre of span) and its 50 ms running mean, and the contact force of pier and pads.

# %%
t = series["time"]
figure, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
axes[0].plot(t, series["displacement"][:, 0], label="horizontal (landward +)")
axes[0].plot(t, series["displacement"][:, 1], label="vertical (up +)")
axes[0].set_ylabel("deck displacement (m)")
axes[0].legend()
axes[1].plot(t, series["rotation_deg"])
axes[1].set_ylabel("rotation (°, anticlockwise +)")
for k, name in enumerate(("horizontal", "vertical")):
    axes[2].plot(t, series["fluid_force"][:, k] / 1e3, lw=0.5, alpha=0.3, color=f"C{k}")
    axes[2].plot(t, series["fluid_force_smoothed"][:, k] / 1e3, color=f"C{k}", label=f"{name} (50 ms mean)")
axes[2].axhline(chain[-1].stage.deck_mass * 9.81 / 1e3, color="0.5", ls=":", label="deck weight")
axes[2].set_ylabel("water force on the deck (kN/m)")
axes[2].set_xlabel("time (s)")
axes[2].legend()
figure.suptitle(f"deck of span 8, seed case at {SPACING:g} m spacing")
figure.tight_layout()
plt.show()

# %% [markdown]
# Snapshots of the stage, read back from its HDF5 file (`sphjax.io.read_snapshots`; schema in
# `docs/output.md`): water coloured by speed, the bed in grey, the deck in red. The pier cap and pads that
# hold the deck are drawn as black outlines: in the 2D slice the water passes through them (most of the
# real water passes beside a pier a few metres wide), so they are not particles of the flow.

# %%
snapshots = read_snapshots(OUT / f"{scene.particles[-1].name}.h5")
chosen = [snapshots[int(i)] for i in np.linspace(0, len(snapshots) - 1, min(4, len(snapshots)))]
structure = chain[-1].stage.structure
figure, axes = plt.subplots(2, 2, figsize=(12, 4.5), sharex=True, sharey=True, layout="constrained")
for axis, snap in zip(axes.ravel(), chosen):
    water = snap.kind == FLUID
    speed = np.linalg.norm(snap.velocity, axis=1)
    shown = axis.scatter(*snap.position[water].T, c=speed[water], s=3, cmap="viridis", vmin=0, vmax=15)
    axis.scatter(*snap.position[~water & (snap.kind != BODY)].T, s=2, c="0.6")
    axis.scatter(*structure.T, s=4, facecolors="none", edgecolors="k", linewidths=0.5)
    axis.scatter(*snap.position[snap.kind == BODY].T, s=6, c="C3")
    axis.set_title(f"t = {snap.time:.2f} s")
    axis.set_aspect("equal")
    axis.set_ylim(-1, 25)
figure.colorbar(shown, ax=axes, label="water speed (m/s)", shrink=0.8)
plt.show()

# %% [markdown]
# ## 2. How the deck's displacement depends on the inflow velocity
#
# The question a user asks next is how much the answer moves with the inflow: if the water were a little
# faster, how much further would the deck go? We take
#
# $$\frac{\partial x_\text{deck}(T)}{\partial v},$$
#
# the horizontal displacement of the deck's centre at the end of the first impact ($T$ =
# `DERIVATIVE_DURATION`) against the seed's inflow velocity $v$, which sets both the speed of the water body
# at t = 0 and the speed of the water kept entering through the face. `jax.jvp` pushes a tangent through the
# whole particle run: `stage_runner(stage, steps)` turns a built stage into one pure `lax.scan` of its step,
# fed by an `InflowSeries`, so it composes with `jax.jvp`, `jax.grad` and `jax.vmap`.
#
# Three choices make the derivative and its check meaningful:
#
# * **float64** (`jax.enable_x64`): a central difference in float32 loses most of its digits.
# * **tight solver tolerances**: the pressure solve to 1e-12 and the deck's ODE (diffrax, inside each fluid
#   step) to 1e-10. The pressure solve is differentiated implicitly and diffrax does not differentiate its
#   step-size choices, so `jax.jvp` gives the derivative of the converged solution; a finite difference also
#   sees the solvers' discrete choices (iterations, accepted sub-steps). At the seed's own tolerances (1e-3
#   and 1e-4) the derivative itself is off by about 2 % and the finite difference changes with its step by
#   several per cent; in float32 the finite difference is off by about half (measured when this notebook
#   was written).
# * **forward mode** for the deck's ODE (`DeckConfig.differentiation = "forward"`): diffrax differentiates a
#   solve either in forward mode (`jax.jvp`) or in reverse mode (`jax.grad`), chosen per solve.
#
# First the stage, built once at the nominal velocity with those settings:

# %%
with jax.enable_x64(True):
    base = seed_scene(SPACING, velocity=VELOCITY, duration=DERIVATIVE_DURATION)
    derivative_scene = dataclasses.replace(
        base,
        particles=(dataclasses.replace(base.particles[-1], ppe_rtol=1e-12),),
        deck=dataclasses.replace(
            base.deck, differentiation="forward", relative_tolerance=1e-10, absolute_tolerance=1e-13
        ),
    )
    inflow = derivative_scene.inflow
    stage = build_stage(
        derivative_scene.particles[0],
        constant_inflow(inflow.surface, inflow.velocity, derivative_scene.duration),
        duration=derivative_scene.duration,
        water=(WaterBody(x=(0.0, inflow.front), z=(0.0, inflow.surface), speed=inflow.velocity),),
        deck=derivative_scene.deck,
        dtype=jnp.float64,
    )
    steps = round(derivative_scene.duration / stage.fluid_config.dt)
    # The pure scan has no host checks, so run the same steps once checked: this raises if a pressure or
    # body solve does not converge at these tolerances or a neighbour list overflows.
    checked = run_stage(
        stage.make_step,
        stage.state,
        stage.params,
        stage.fluid_config,
        steps=steps,
        observe=deck_observer,
        label="checked float64 run",
    )
    start_x = float(stage.state.bodies.position[0, 0])
    print(
        f"{steps} steps of {stage.fluid_config.dt * 1e3:.2f} ms in float64; the checked run moved the deck "
        f"{float(checked.records['position'][-1, 0]) - start_x:.4f} m landward"
    )

# %% [markdown]
# The displacement as a function of two velocities, the water entering at the face and the water body moving
# at t = 0, so that we see which of them matters; the seed's $v$ sets both, and its derivative is the sum of
# the two partial derivatives. Each is one `jax.jvp` (a forward pass carrying a tangent); `jax.vmap` over the
# two unit tangents does both in one pass (this is what `jax.jacfwd` does).

# %%
particles = stage.state.fluid.particles
moving_at_start = np.asarray((particles.kind == FLUID) & particles.active)  # the water body
runner = stage_runner(stage, steps)


def deck_displacement(velocities):
    """Horizontal displacement (m) of the deck's centre after `steps` steps, for the face inflow velocity
    `velocities[0]` and the water body's initial velocity `velocities[1]` (m/s)."""
    face, body = velocities[0], velocities[1]
    series = stage.params.series
    series = eqx.tree_at(lambda s: s.velocity, series, jnp.full_like(series.velocity, face))
    velocity = jnp.where(moving_at_start[:, None], body * jnp.asarray([[1.0, 0.0]]), particles.velocity).astype(
        particles.velocity.dtype
    )
    state = eqx.tree_at(lambda s: s.fluid.particles.velocity, stage.state, velocity)
    final, _, _ = runner(series, state)
    return final.bodies.position[0, 0] - stage.state.bodies.position[0, 0]


with jax.enable_x64(True):
    nominal = jnp.asarray([VELOCITY, VELOCITY])
    began = time.perf_counter()
    values, partials = jax.jit(jax.vmap(lambda tangent: jax.jvp(deck_displacement, (nominal,), (tangent,))))(jnp.eye(2))
    displacement = float(values[0])
    face_partial, body_partial = (float(p) for p in partials)
    jvp_total = face_partial + body_partial
    print(f"jax.jvp in {time.perf_counter() - began:.0f} s (with compilation)")
    print(f"deck displacement at {derivative_scene.duration:g} s: {displacement:.6f} m")
    print(f"  d/d(face inflow velocity)       {face_partial:+.6f} m per m/s")
    print(f"  d/d(water body's velocity)      {body_partial:+.6f} m per m/s")
    print(f"  d/d(inflow velocity), the sum   {jvp_total:+.6f} m per m/s")

# %% [markdown]
# The check: central differences of the same function, $[x(v + h) - x(v - h)] / 2h$. The step must be small
# enough that no discrete event of the run changes between $v - h$ and $v + h$ (a buffer particle crossing
# the face one step earlier, a contact made or lost), and large enough that the solvers' remaining noise
# (≈ 1e-9 m at these tolerances) is small against $2h \cdot \partial x / \partial v$: $h$ = 1e-4 m/s (1e-5 of
# $v$) is in that window; 1e-6 is already too small for the body's adaptive sub-steps.

# %%
STEP = 1e-4  # m/s

with jax.enable_x64(True):
    forward = jax.jit(deck_displacement)

    def central(direction):
        direction = jnp.asarray(direction, dtype=jnp.float64)
        return float((forward(nominal + STEP * direction) - forward(nominal - STEP * direction)) / (2 * STEP))

    fd_total, fd_face, fd_body = central([1.0, 1.0]), central([1.0, 0.0]), central([0.0, 1.0])

relative_error = abs(jvp_total - fd_total) / abs(fd_total)
print(f"{'':32s}{'jax.jvp':>12s}{'central FD':>12s}")
print(f"{'d/d(face inflow velocity)':32s}{face_partial:12.6f}{fd_face:12.6f}")
print(f"{'d/d(water body velocity)':32s}{body_partial:12.6f}{fd_body:12.6f}")
print(f"{'d/d(inflow velocity)':32s}{jvp_total:12.6f}{fd_total:12.6f}   relative difference {relative_error:.1e}")
print(
    f"a 1 m/s faster inflow moves the deck about {100 * jvp_total:.1f} cm further in the first "
    f"{derivative_scene.duration:g} s (of {100 * displacement:.0f} cm); elasticity "
    f"(v / x) dx/dv = {VELOCITY * jvp_total / displacement:.2f}"
)

# %% [markdown]
# ### What the derivative says
#
# * **Units and use.** $\partial x / \partial v$ is metres of deck displacement per m/s of inflow velocity. It
#   is a linear forecast: a velocity $\delta v$ faster moves the deck about $\delta v \cdot \partial x /
#   \partial v$ further in the same time, without another run. The *elasticity* $(v/x)\, \partial x /
#   \partial v$ compares relative changes: near 1, a per cent more velocity gives about a per cent more
#   displacement; above 1 the deck's motion amplifies changes of the inflow. Expect it well above 1 here:
#   the water's push grows roughly like $\rho v^2$ (elasticity 2 for the deck's acceleration), and faster
#   water also arrives earlier, leaving the deck more time to move before $T$.
# * **Which water pushes.** The two partial derivatives split the sensitivity between the water body that
#   hits the deck and the water kept entering through the face, about 35 m upstream of it. In the impact phase the water body's own speed
#   dominates; the face's water reaches the deck only through the pressure field (the water is
#   incompressible, so a faster inflow pushes the whole column at once).
# * **Where it holds.** A derivative is local. It is smooth through the impact, but whether the deck is
#   washed away is a threshold (its centre leaves the pier cap, or it turns past 90°): the derivative
#   of a yes/no answer is zero almost everywhere. To find the velocity at which the deck is lost, use a
#   sweep or a bisection over runs (`python -m experiments.washaway_threshold`); the derivative tells how
#   fast the displacement grows near a given velocity, for example to steer that search or to propagate
#   an uncertainty of the inflow ($\sigma_x \approx |\partial x / \partial v|\, \sigma_v$).
# * **How long it holds.** Later in the run the deck makes and breaks contact with its pads and the water
#   breaks up; the displacement then depends on the velocity in an increasingly irregular way, and the
#   derivative of one run says less about the neighbouring ones. At 1 m spacing, when this notebook was
#   written, the jvp and the finite difference agreed to a few 1e-5 up to T = 1.2 s; at T = 1.6 s the
#   finite difference already changed with its step (by 1e-3 relative between h = 1e-5 and 1e-4, by 10 %
#   at 1e-3): discrete events fall within the step. Differentiate the phase you want to understand, at a
#   spacing whose answer you trust.
# * **Resolution.** At 1 m spacing the deck is a few dozen particles: the numbers here show the method,
#   not the bridge. Rerun with a smaller `SPACING` before reading them as an engineering answer.

# %% [markdown]
# The figures of this run, as one JSON line (the notebook test reads it):

# %%
print(
    json.dumps(
        {
            "spacing_m": SPACING,
            "derivative_duration_s": derivative_scene.duration,
            "displacement_m": displacement,
            "jvp": jvp_total,
            "finite_difference": fd_total,
            "relative_error": relative_error,
            "jvp_face": face_partial,
            "jvp_body": body_partial,
            "finite_difference_face": fd_face,
            "finite_difference_body": fd_body,
            "step": STEP,
            "washed_away": result["washed_away"],
            "max_rotation_deg": result["max_rotation_deg"],
        }
    )
)
