"""Documentation figures analogous to Spirito (2025), Figs. 3, 4, 6, 7, 8, 10, plus a
residual map of the control models (``muscle-ros figures --out DIR``).

Everything is computed from :mod:`muscle_ros.models`; no ROS. Matplotlib is used through
its object API (``matplotlib.figure.Figure``), so no GUI backend is needed.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from muscle_ros.models import (TABLE_7_ALPHA, BrownModel, ControlModel, EvaluationModel,
                               EyePlant, EyeState, SpindleIa, SpindleII, WintersModel)
from muscle_ros.graph.schema import SPINDLE
from muscle_ros.models.identify import evaluation_rest_lengths
from muscle_ros.tools import command, spinal_figures

DPI = 100
RAMP_SPEEDS = (5.0, 10.0, 25.0, 50.0)          # mm/s
RAMP_AMPLITUDE = 5.0                           # mm
HOLD = 1.0                                     # s
FORCE_LENGTH_RATES = (0.0, 30.0, 60.0, 120.0)  # pps (paper Fig. 6)
LENGTHS = np.linspace(0.4, 1.5, 221)           # L/L_o
ALPHAS = np.linspace(0.0, 120.0, 121)          # pps


def _save(fig: Figure, out_dir: Path, name: str) -> Path:
    """PNG at DPI, reduced to a 256-colour palette (files stay well under 120 KB)."""
    path = out_dir / name
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format='png')
    buf.seek(0)
    with Image.open(buf) as img:
        img.convert('RGB').quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
            path, optimize=True)
    return path


# --------------------------------------------------------------------------- Fig. 3

def fig3_passive(out_dir: Path) -> Path:
    """Passive force: evaluation F_p (Eq. 9) vs control models at α = 0 vs literature."""
    L = LENGTHS
    ev, ident, pub = EvaluationModel(), ControlModel(), ControlModel.published()
    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.add_subplot()
    ax.axhline(0.0, color='0.6', lw=0.8)
    ax.axvline(1.0, color='0.85', lw=0.8)
    ax.plot(L, ev.passive(L), color='tab:blue', lw=2.2, label='evaluation $F_p$ (Eq. 9, Table 2)')
    ax.plot(L, ident.net_force(0.0, L), color='tab:purple', lw=1.8, ls='--',
            label=r'control, identified: $K(0,L)\,(L-L_0(0))$')
    ax.plot(L, pub.net_force(0.0, L), color='tab:pink', lw=1.5, ls=':',
            label='control, published (Tables 3–4), α = 0')
    ax.plot(L, WintersModel().passive(L), color='tab:green', lw=1.3,
            label='Winters $F_p$ (Eq. 6)')
    ax.plot(L, BrownModel().passive(L), color='tab:olive', lw=1.3, ls='-.',
            label=r'Brown $F_{PE}=-0.02\,e^{13.8-18.7L}$ (compressive only)')
    ax.set_ylim(-0.6, 2.3)
    ax.set_xlim(L[0], L[-1])
    ax.set_xlabel(r'muscle length $L$ [$L/L_o$]')
    ax.set_ylabel(r'passive force [$F/F_o$] (unsaturated)')
    ax.set_title('Passive force (cf. paper Fig. 3)')
    ax.legend(loc='upper left', fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, out_dir, 'fig3_passive.png')


# --------------------------------------------------------------------------- Fig. 4

def _extracted_stiffness(alpha_step=10.0, length_step=0.05, min_stretch=0.03):
    """Stiffness points of the evaluation model, K = (F_L + F_p)/(L − L0(α)) (paper §4.2)."""
    ev = EvaluationModel(policy='extrapolate')
    alphas = np.arange(0.0, 120.0 + 1e-9, alpha_step)
    rest = evaluation_rest_lengths(ev, alphas)
    a, L = np.meshgrid(alphas, np.arange(0.4, 1.5 + 1e-9, length_step), indexing='ij')
    stretch = L - rest[:, None]
    keep = np.abs(stretch) > min_stretch
    K = ev.net_force(a, L)[keep] / stretch[keep]
    return a[keep], L[keep], K


def fig4_stiffness(out_dir: Path) -> Path:
    """K(α, L) of the identified control model with the evaluation model's stiffness points."""
    ident = ControlModel()
    a, L = np.meshgrid(np.linspace(0, 120, 61), np.linspace(0.4, 1.5, 56), indexing='ij')
    K = ident.stiffness(a, L)
    pa, pL, pK = _extracted_stiffness()
    fig = Figure(figsize=(10.5, 4.5))
    ax = fig.add_subplot(1, 2, 1, projection='3d')
    ax.plot_surface(a, L, K, cmap='viridis', rcount=30, ccount=28, linewidth=0,
                    antialiased=False, alpha=0.85)
    ax.scatter(pa, pL, pK, s=5, color='k', depthshade=False, label='evaluation model points')
    ax.set_xlabel('α [pps]')
    ax.set_ylabel(r'$L$ [$L/L_o$]')
    ax.set_zlabel(r'$K$ [$F_o/L_o$]')
    ax.view_init(elev=24, azim=-128)
    ax.set_title('identified $K(α, L)$ surface and\n'
                 r'points $(F_L+F_p)/(L-L_0(α))$, $|L-L_0|>0.03$', fontsize=9)
    ax.legend(loc='upper left', fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    cs = ax2.contourf(a, L, K, levels=np.arange(-0.2, 3.81, 0.2), cmap='viridis')
    fig.colorbar(cs, ax=ax2, label=r'$K$ [$F_o/L_o$]')
    ax2.plot(ALPHAS, ident.rest_length(ALPHAS), color='w', lw=2, label=r'identified $L_0(α)$')
    ax2.plot(ALPHAS, evaluation_rest_lengths(EvaluationModel(policy='extrapolate'), ALPHAS),
             color='tab:red', lw=1.2, ls='--', label=r'evaluation rest length')
    ax2.set_xlabel('α [pps]')
    ax2.set_ylabel(r'$L$ [$L/L_o$]')
    ax2.set_title('identified stiffness (filled contour)', fontsize=9)
    ax2.legend(loc='upper right', fontsize=8)
    fig.suptitle('Control-model stiffness K(α, L) (cf. paper Fig. 4)')
    fig.subplots_adjust(left=0.02, right=0.97, bottom=0.12, top=0.86, wspace=0.12)
    return _save(fig, out_dir, 'fig4_stiffness.png')


# --------------------------------------------------------------------------- Fig. 6

def fig6_force_length(out_dir: Path) -> Path:
    """Isometric force: evaluation vs control (identified, published) at α ∈ {0, 30, 60, 120}."""
    L = np.linspace(0.4, 1.5, 441)
    ev, ident, pub = EvaluationModel(), ControlModel(), ControlModel.published()
    colors = ('tab:gray', 'tab:blue', 'tab:orange', 'tab:red')
    fig = Figure(figsize=(11, 4.6))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, other, name in ((axes[0], ident, 'identified'), (axes[1], pub, 'published (Tables 3–4)')):
        for alpha, c in zip(FORCE_LENGTH_RATES, colors):
            ax.plot(L, ev.force(alpha, L), color=c, lw=2.2, alpha=0.55,
                    label=f'evaluation, α = {alpha:g} pps')
            ax.plot(L, other.force(alpha, L), color=c, lw=1.4, ls='--',
                    label=f'control, α = {alpha:g} pps')
        ax.set_xlabel(r'muscle length $L$ [$L/L_o$]')
        ax.set_title(f'evaluation (solid) vs control {name} (dashed)', fontsize=9)
        ax.set_xlim(L[0], L[-1])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(r'isometric force $F_{ISO}$ [$F/F_o$]')
    axes[0].set_ylim(-0.05, 2.6)
    axes[0].legend(loc='upper left', fontsize=7, ncol=2)
    fig.suptitle('Isometric force–length curves (cf. paper Fig. 6)')
    fig.tight_layout()
    return _save(fig, out_dir, 'fig6_force_length.png')


# --------------------------------------------------------------------------- Figs. 7–8

def ramp_and_hold(speed, amplitude=RAMP_AMPLITUDE, hold=HOLD, dt=5e-4, pre=0.2, post=0.6):
    """Stretch 0 → amplitude [mm] at ``speed`` [mm/s], hold, release → (t, L, L̇)."""
    ramp = amplitude / speed
    t = np.arange(0.0, pre + 2 * ramp + hold + post, dt)
    knots = [0.0, pre, pre + ramp, pre + ramp + hold, pre + 2 * ramp + hold, t[-1] + 1.0]
    L = np.interp(t, knots, [0.0, 0.0, amplitude, amplitude, 0.0, 0.0])
    L_dot = np.select([(t >= pre) & (t < pre + ramp),
                       (t >= pre + ramp + hold) & (t < pre + 2 * ramp + hold)],
                      [speed, -speed], 0.0)
    return t, L, L_dot


def _spindle_figure(out_dir: Path, spindle, name: str, title: str, note: str) -> Path:
    fig = Figure(figsize=(8, 6.2))
    ax_len, ax_rate = fig.subplots(2, 1, sharex=True, height_ratios=(1, 2.2))
    colors = ('tab:blue', 'tab:green', 'tab:orange', 'tab:red')
    for speed, c in zip(RAMP_SPEEDS, colors):
        t, L, L_dot = ramp_and_hold(speed)
        ax_len.plot(t, L, color=c, lw=1.4, label=f'{speed:g} mm/s')
        ax_rate.plot(t, spindle.response(t, L, L_dot), color=c, lw=1.3, label=f'{speed:g} mm/s')
    ax_len.set_ylabel('stretch $L$ [mm]')
    ax_len.legend(loc='upper right', fontsize=8, title='ramp speed', title_fontsize=8)
    ax_len.grid(alpha=0.3)
    ax_rate.set_ylabel('firing rate [pps]')
    ax_rate.set_xlabel('time [s]')
    ax_rate.grid(alpha=0.3)
    ax_rate.text(0.99, 0.97, note, transform=ax_rate.transAxes, ha='right', va='top', fontsize=8)
    ax_len.set_title(title)
    fig.tight_layout()
    return _save(fig, out_dir, name)


def fig7_spindle_ia(out_dir: Path) -> Path:
    return _spindle_figure(out_dir, SpindleIa(), 'fig7_spindle_ia.png',
                           'Spindle Ia, ramp-and-hold 0 → 5 mm (cf. paper Fig. 7)',
                           'Table 5, γ = 0; decays to $K_γ γ$ on hold, silent while shortening')


def fig8_spindle_ii(out_dir: Path) -> Path:
    return _spindle_figure(out_dir, SpindleII(), 'fig8_spindle_ii.png',
                           'Spindle II, ramp-and-hold 0 → 5 mm (cf. paper Fig. 8)',
                           r'Table 6, γ = 0; on hold → $K_L(L-\bar L)$ = 10.8 pps')


# --------------------------------------------------------------------------- Fig. 10

REFERENCE_LENGTH = SPINDLE["reference_length"].default     # L/L_o of zero spindle stretch
OPTIMAL_LENGTH_MM = SPINDLE["optimal_length_mm"].default     # L_o [mm]


def eye_step_response(duration=25.0, dt=1e-3, spindle_reference_length=REFERENCE_LENGTH,
                      optimal_length_mm=OPTIMAL_LENGTH_MM, alphas=TABLE_7_ALPHA):
    """Open-loop Table 7 step from θ = 0: exact-ZOH plant and both muscles' spindles.

    Spindle stretch [mm] = (L − spindle_reference_length)·optimal_length_mm.
    Returns a dict of time series (t [s], θ [rad], F1, F2 [F/F_o], Ia1, Ia2, II1, II2 [pps]).
    """
    eye = EyePlant()
    a1, a2 = alphas
    n = int(round(duration / dt)) + 1
    out = {k: np.empty(n) for k in ('t', 'theta', 'F1', 'F2', 'Ia1', 'Ia2', 'II1', 'II2')}
    spindles = [(SpindleIa(), 'Ia'), (SpindleII(), 'II')]
    states = {(kind, m): sp.initial_state() for sp, kind in spindles for m in (1, 2)}
    s = EyeState(0.0, 0.0)
    for k in range(n):
        L1, L2 = eye.lengths(s.theta)
        Ld1, Ld2 = eye.length_rates(s.omega)
        F1, F2 = float(eye.muscle_force(0, a1, L1)), float(eye.muscle_force(1, a2, L2))
        out['t'][k], out['theta'][k], out['F1'][k], out['F2'][k] = k * dt, s.theta, F1, F2
        for sp, kind in spindles:
            for m, L, Ld in ((1, L1, Ld1), (2, L2, Ld2)):
                x = (L - spindle_reference_length) * optimal_length_mm
                states[kind, m], y = sp.step(states[kind, m], x, Ld * optimal_length_mm, 0.0, dt)
                out[f'{kind}{m}'][k] = y
        s = eye.step(s, float(eye.torque(F1, F2)), dt)
    return out


def fig10_eye(out_dir: Path, spindle_reference_length=REFERENCE_LENGTH,
              optimal_length_mm=OPTIMAL_LENGTH_MM) -> Path:
    r = eye_step_response(spindle_reference_length=spindle_reference_length,
                          optimal_length_mm=optimal_length_mm)
    t = r['t']
    theta_star = 0.5 - ControlModel().rest_length(TABLE_7_ALPHA[0])
    fig = Figure(figsize=(8, 8))
    ax_th, ax_f, ax_s = fig.subplots(3, 1, sharex=True)
    ax_th.plot(t, r['theta'], color='k', lw=1.6, label='θ(t)')
    ax_th.axhline(theta_star, color='tab:red', ls='--', lw=1,
                  label=rf'$\theta_{{eq}}=L_{{10}}-L_0(84)$ = {theta_star:.4f} rad')
    i63 = int(np.argmax(r['theta'] >= 0.632 * theta_star))
    ax_th.plot(t[i63], r['theta'][i63], 'o', color='tab:red', ms=4,
               label=f'63 % at t = {t[i63]:.2f} s')
    ax_th.set_ylabel('θ [rad]')
    ax_th.legend(loc='lower right', fontsize=8)
    ax_f.plot(t, r['F1'], color='tab:blue', lw=1.4, label='muscle 1 (α₁ = 84 pps)')
    ax_f.plot(t, r['F2'], color='tab:orange', lw=1.4, label='muscle 2 (α₂ = 24 pps, slack)')
    ax_f.set_ylabel(r'muscle force [$F/F_o$]')
    ax_f.legend(loc='upper right', fontsize=8)
    ax_s.plot(t, r['Ia1'], color='tab:blue', lw=1.2, label='Ia, muscle 1')
    ax_s.plot(t, r['Ia2'], color='tab:orange', lw=1.2, label='Ia, muscle 2')
    ax_s.plot(t, r['II1'], color='tab:blue', lw=1.2, ls='--', label='II, muscle 1')
    ax_s.plot(t, r['II2'], color='tab:orange', lw=1.2, ls='--', label='II, muscle 2')
    ax_s.set_ylabel('spindle rate [pps]')
    ax_s.set_xlabel('time [s]')
    ax_s.legend(loc='center right', fontsize=8, ncol=2)
    for ax in (ax_th, ax_f, ax_s):
        ax.grid(alpha=0.3)
    ax_th.set_title('Eye, open-loop Table 7 step α = (84, 24) pps from θ = 0 '
                    '(cf. paper Fig. 10)\n'
                    f'J = R = 1, β = 20; spindle stretch = (L − {spindle_reference_length:g})'
                    f'·{optimal_length_mm:g} mm', fontsize=10)
    fig.tight_layout()
    return _save(fig, out_dir, 'fig10_eye.png')


# --------------------------------------------------------------------------- residuals

def residual_map(out_dir: Path) -> Path:
    """Control − evaluation (saturated forces) on α × L, identified and published."""
    ev = EvaluationModel()
    a, L = np.meshgrid(ALPHAS, LENGTHS, indexing='ij')
    target = ev.force(a, L)
    fig = Figure(figsize=(11.5, 4.6))
    axes = fig.subplots(1, 2)
    for ax, model, name in ((axes[0], ControlModel(), 'identified'),
                            (axes[1], ControlModel.published(), 'published (Tables 3–4)')):
        r = model.force(a, L) - target
        lim = float(np.abs(r).max())
        im = ax.pcolormesh(a, L, r, cmap='RdBu_r', vmin=-lim, vmax=lim, shading='auto')
        fig.colorbar(im, ax=ax, label=r'$F_{control}-F_{evaluation}$ [$F/F_o$]')
        ax.set_xlabel('α [pps]')
        ax.set_ylabel(r'$L$ [$L/L_o$]')
        rms = float(np.sqrt(np.mean(r**2)))
        ax.set_title(f'{name}: max |r| = {lim:.3f}, RMS = {rms:.4f}', fontsize=9)
    fig.suptitle('Control-model force residuals vs the evaluation model '
                 '(121 × 221 grid; cf. paper Figs. 5–6)')
    fig.tight_layout()
    return _save(fig, out_dir, 'residuals.png')


FIGURES = {
    'fig3_passive': fig3_passive,
    'fig4_stiffness': fig4_stiffness,
    'fig6_force_length': fig6_force_length,
    'fig7_spindle_ia': fig7_spindle_ia,
    'fig8_spindle_ii': fig8_spindle_ii,
    'fig10_eye': fig10_eye,
    'residuals': residual_map,
    'spinal_pathologies': lambda out: spinal_figures.pathology_figure(
        Path(out) / 'spinal_pathologies.png'),
    'spinal_clonus': lambda out: spinal_figures.clonus_figure(Path(out) / 'spinal_clonus.png'),
}


def render_all(out_dir, only=None, spindle_reference_length=REFERENCE_LENGTH,
               optimal_length_mm=OPTIMAL_LENGTH_MM) -> list[Path]:
    """Write every figure (or those named in ``only``) as PNG into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in FIGURES.items():
        if only and name not in only:
            continue
        if make is fig10_eye:
            paths.append(make(out_dir, spindle_reference_length, optimal_length_mm))
        else:
            paths.append(make(out_dir))
    return paths


def arguments(parser):
    parser.add_argument('--out', default='docs/figures', help='output directory')
    parser.add_argument('--only', nargs='+', choices=sorted(FIGURES), metavar='FIGURE',
                        help=f"render only these: {', '.join(FIGURES)}")
    parser.add_argument('--spindle-reference-length', type=float, default=REFERENCE_LENGTH,
                        help='L [L/L_o] of zero spindle stretch (fig10)')
    parser.add_argument('--optimal-length-mm', type=float, default=OPTIMAL_LENGTH_MM,
                        help='L_o in mm for the spindle stretch (fig10)')


def main(argv=None) -> int:
    """``muscle-ros figures`` → exit code 0; prints the path of every figure written."""
    parser = command.parser('figures', __doc__)
    arguments(parser)
    return command.run(_figures, parser.parse_args(argv))


def _figures(args) -> int:
    for path in render_all(args.out, args.only, args.spindle_reference_length,
                           args.optimal_length_mm):
        print(path)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
