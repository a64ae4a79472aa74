"""
Identification of the base parameters and friction from measured motion and torque (pure).

Gautier & Khalil's inverse-dynamic-model least squares, as a real setup must do it:

1. **Samples** (t, q, qd, tau) of the motor joints, as /joint_states gives them (no
   acceleration). Resampled on a uniform grid at the median rate (q, qd by cubic splines, tau
   linearly: it is piecewise constant at the drive's rate).
2. **Zero-phase filtering**: a Butterworth low-pass (order FILTER_ORDER, cutoff cutoff_hz) run
   forward and backward (scipy.signal.sosfiltfilt), so it adds no delay and no phase shift, on
   q and qd; the acceleration is the 5-point central difference (4th order) of the filtered
   velocity. The regressor built from these and the measured torque then both pass the *same*
   zero-phase filter (Gautier's parallel filtering: tau = W phi is linear, so F[tau] =
   F[W] phi exactly, also across the Coulomb steps). EDGE_S at each end is dropped (the
   filter's start-up), then every ``decimate``-th row kept (by default rows at
   ROW_RATE_PER_CUTOFF x the cutoff: above the new Nyquist the filter has removed everything,
   and the noise of successive rows is nearly uncorrelated, as the covariance assumes).
3. **Weighted least squares** on the base regressor: an ordinary LS first gives each motor's
   residual standard deviation sigma_k (sigma_k^2 = |rho_k|^2 / (n_k - r)); the rows of motor k
   are then weighted by 1 / sigma_k, solved again, and the covariance of the estimate is
   sigma_w^2 (Ww^T Ww)^-1. Relative standard deviation = 100 std / |beta| (%). Rows of motor k
   where |qd_k| < min_speed_rad_s are left out (near a velocity reversal the Coulomb term's
   sign is not measurable).
4. **Physical consistency** (:func:`consistent_standard`): a standard parameter set whose
   base combinations are the identified ones, with each body's pseudo-inertia matrix
   [[tr(J)/2 I - J, MS], [MS^T, M]] positive semidefinite (Wensing, Kim & Slotine 2017: equivalent
   to a positive mass and a positive-definite inertia about the centre of mass satisfying the
   triangle inequalities), rotor inertia and friction >= 0, found by a semidefinite program
   (cvxpy + SCS/Clarabel): minimise the Mahalanobis distance of P phi to the identified beta
   plus a small pull to the prior (nominal) phi, which fixes what the torques do not determine.

The pendulum test (test_identification.py) checks steps 1-3 against an analytic single link.
"""

from dataclasses import dataclass
import math
from typing import Callable, Optional, Sequence, Tuple

import numpy as np

FILTER_ORDER = 4
EDGE_S = 0.5                  # dropped at each end after the zero-phase filter
MIN_DURATION_S = 3.0          # shorter: 'too short'
MIN_SPEED_RAD_S = 0.05        # rows of a motor slower than this are left out (Coulomb sign)
ROW_RATE_PER_CUTOFF = 2.5      # rows kept after the filter: at this multiple of its cutoff
GAP_FACTOR = 2.5              # a step in the stamps above this x the median is a gap
GAP_GUARD_S = 0.1             # rows this close to a gap are not used (the filter's reach)
DELAY_SEARCH_S = 0.006        # torque delays tried: +-6 ms
DELAY_STEP_S = 0.0005
COND_MAX = 1000.0             # cond(weighted base regressor) above this: too little excitation


@dataclass(frozen=True)
class Samples:
    """Measured motor signals: t (N,) s, q, qd, tau (N, m)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray


@dataclass(frozen=True)
class Prepared:
    """Uniformly resampled signals: q, qd filtered, qdd estimated, tau as measured."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    rate_hz: float
    cutoff_hz: float
    valid: Optional[np.ndarray] = None     # (N,) False near a gap in the measured stamps


@dataclass(frozen=True)
class Filtered:
    """The filtered, decimated rows of one record: regressor Wf (N, m, r), torque yf (N, m)."""

    t: np.ndarray
    Wf: np.ndarray
    yf: np.ndarray
    mask: np.ndarray
    t_full: np.ndarray          # the filtered torque at the full rate (for delayed())
    yf_full: np.ndarray
    delay_s: float = 0.0


def check_samples(s: Samples, min_duration_s: float = MIN_DURATION_S) -> str:
    """'' when the samples can be identified from, else what is missing or wrong."""
    n = len(s.t)
    if n < 16:
        return f'too few samples ({n}; need at least 16)'
    for name in ('q', 'qd', 'tau'):
        a = getattr(s, name)
        if a.shape[0] != n:
            return f'{name} has {a.shape[0]} samples but t has {n}'
        if not np.isfinite(a).all():
            return f'{name} holds non-finite values'
    if not np.all(np.diff(s.t) > 0):
        return 'sample times not strictly increasing'
    span = float(s.t[-1] - s.t[0])
    if span < min_duration_s + 2 * EDGE_S:
        return (f'too short: {span:.2f} s of samples, need at least '
                f'{min_duration_s + 2 * EDGE_S:.1f} s')
    return ''


def lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float, order: int = FILTER_ORDER
            ) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0 (forward-backward: no delay)."""
    from scipy.signal import butter, sosfiltfilt
    sos = butter(order, cutoff_hz, btype='low', fs=rate_hz, output='sos')
    return sosfiltfilt(sos, x, axis=0)


def derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Return dx/dt along axis 0: 5-point central difference inside, 2nd order at the ends."""
    x = np.asarray(x, dtype=float)
    d = np.gradient(x, dt, axis=0, edge_order=2)
    if x.shape[0] >= 5:
        d[2:-2] = (x[:-4] - 8.0 * x[1:-3] + 8.0 * x[3:-1] - x[4:]) / (12.0 * dt)
    return d


def prepare(s: Samples, cutoff_hz: float = 8.0) -> Prepared:
    """Resample uniformly, filter q and qd with zero phase, estimate qdd (module doc, 1-2)."""
    from scipy.interpolate import CubicSpline
    t = np.asarray(s.t, dtype=float)
    dt = float(np.median(np.diff(t)))
    rate = 1.0 / dt
    tu = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    if len(tu) == len(t) and np.allclose(tu, t, rtol=0.0, atol=1e-6 * dt):
        q, qd, tau = (np.asarray(a, dtype=float) for a in (s.q, s.qd, s.tau))
    else:
        q = CubicSpline(t, s.q, axis=0)(tu)
        qd = CubicSpline(t, s.qd, axis=0)(tu)
        tau = np.stack([np.interp(tu, t, s.tau[:, k]) for k in range(s.tau.shape[1])], axis=1)
    cut = min(cutoff_hz, 0.45 * rate)
    qf, qdf = lowpass(q, rate, cut), lowpass(qd, rate, cut)
    # a gap in the stamps (a publisher that was not scheduled) leaves the interpolated torque
    # wrong over it: rows within GAP_GUARD_S of one are not used
    valid = np.ones(len(tu), dtype=bool)
    for i in np.flatnonzero(np.diff(t) > GAP_FACTOR * dt):
        valid[(tu >= t[i] - GAP_GUARD_S) & (tu <= t[i + 1] + GAP_GUARD_S)] = False
    return Prepared(tu, qf, qdf, derivative(qdf, dt), tau, rate, cut, valid)


def filtered_rows(p: Prepared, regressor: Callable[[np.ndarray, np.ndarray, np.ndarray],
                                                   np.ndarray],
                  decimate: Optional[int] = None, edge_s: float = EDGE_S,
                  min_speed_rad_s: float = MIN_SPEED_RAD_S, delay_s: float = 0.0) -> Filtered:
    """
    Return the rows of one record after parallel filtering (module doc, 2).

    The regressor (N, m, r) of the filtered state and the measured torque both pass the same
    zero-phase low-pass (a Coulomb step in the torque is smeared exactly as the sign column
    is), then the edges are cut and every decimate-th row kept (default: rows at about
    ROW_RATE_PER_CUTOFF x the cutoff, so that the filtered noise of successive rows is nearly
    uncorrelated and the least-squares standard deviations are not too optimistic).
    delay_s: the torque is taken at t + delay_s (a torque measured late), see estimate_delay.
    """
    if decimate is None:
        decimate = int(p.rate_hz / (ROW_RATE_PER_CUTOFF * p.cutoff_hz))
    W = regressor(p.q, p.qd, p.qdd)
    n, m, r = W.shape
    Wf = lowpass(W.reshape(n, m * r), p.rate_hz, p.cutoff_hz).reshape(n, m, r)
    yf = lowpass(p.tau, p.rate_hz, p.cutoff_hz)
    edge = int(math.ceil(edge_s * p.rate_hz))
    keep = slice(edge, n - edge, max(1, int(decimate)))
    mask = speed_mask(p.qd[keep], min_speed_rad_s)
    if p.valid is not None:
        mask &= p.valid[keep][:, None]
    return Filtered(p.t[keep], Wf[keep], yf[keep], mask, p.t, yf, delay_s)


def delayed(f: Filtered, delay_s: float) -> Filtered:
    """Return the same rows with the filtered torque read at t + delay_s (interpolated)."""
    y = np.stack([np.interp(f.t + delay_s, f.t_full, f.yf_full[:, k])
                  for k in range(f.yf_full.shape[1])], axis=1)
    return Filtered(f.t, f.Wf, y, f.mask, f.t_full, f.yf_full, delay_s)


def estimate_delay(rows: Sequence[Filtered], max_delay_s: float = DELAY_SEARCH_S,
                   step_s: float = DELAY_STEP_S) -> Tuple[float, Sequence[Filtered]]:
    """
    Return (delay_s, rows at that delay): the torque delay that fits best.

    The weighted least squares is solved for each delay in [-max_delay_s, max_delay_s] by
    step_s; the delay with the smallest sum of weighted squared residuals wins (the torque of a
    drive is measured at its own instants: a delay of a few ms shows as a bias of the viscous
    friction and the rotor inertia).
    """
    best = (math.inf, 0.0, rows)
    for d in np.arange(-max_delay_s, max_delay_s + 0.5 * step_s, step_s):
        cand = [delayed(f, float(d)) for f in rows]
        res = identify(cand)
        score = float(np.sum(np.square(res.sigma)))
        if score < best[0]:
            best = (score, float(d), cand)
    return best[1], best[2]


# ---------------------------------------------------------------------------- least squares
@dataclass(frozen=True)
class LsResult:
    """Weighted LS estimate: beta, std, rel_std_pct (%), sigma per row type, cond, rows used."""

    beta: np.ndarray
    std: np.ndarray
    rel_std_pct: np.ndarray
    sigma: np.ndarray
    condition_number: float
    rows: int
    covariance: np.ndarray


def speed_mask(qd: np.ndarray, min_speed_rad_s: float = MIN_SPEED_RAD_S) -> np.ndarray:
    """(N, m) True where the row of that joint is used (|qd| >= min_speed_rad_s)."""
    return np.abs(qd) >= min_speed_rad_s


def weighted_least_squares(Wb: np.ndarray, y: np.ndarray,
                           mask: Optional[np.ndarray] = None) -> LsResult:
    """
    Solve y ~ Wb beta with per-row-type weights 1 / sigma_k (see the module doc).

    Wb (N, m, r), y (N, m), mask (N, m) bool (rows used). ValueError when a row type has
    fewer rows than r + 1 or the regressor is rank deficient.
    """
    Wb = np.asarray(Wb, dtype=float)
    y = np.asarray(y, dtype=float)
    n, m, r = Wb.shape
    mask = np.ones((n, m), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    blocks = [(Wb[mask[:, k], k, :], y[mask[:, k], k]) for k in range(m)]
    A = np.vstack([b[0] for b in blocks])
    b = np.concatenate([b[1] for b in blocks])
    beta0 = np.linalg.lstsq(A, b, rcond=None)[0]
    sigma = np.empty(m)
    for k, (Ak, bk) in enumerate(blocks):
        if len(bk) <= r:
            raise ValueError(f'row type {k}: {len(bk)} usable rows, need more than {r}')
        res = bk - Ak @ beta0
        sigma[k] = max(math.sqrt(float(res @ res) / (len(bk) - r)), 1e-12)
    Aw = np.vstack([Ak / sigma[k] for k, (Ak, _) in enumerate(blocks)])
    bw = np.concatenate([bk / sigma[k] for k, (_, bk) in enumerate(blocks)])
    beta, _, rank, sv = np.linalg.lstsq(Aw, bw, rcond=None)
    if rank < r:
        raise ValueError(f'base regressor rank {rank} < {r} parameters')
    res = bw - Aw @ beta
    s2 = float(res @ res) / max(len(bw) - r, 1)
    cov = s2 * np.linalg.inv(Aw.T @ Aw)
    std = np.sqrt(np.diag(cov))
    with np.errstate(divide='ignore', invalid='ignore'):
        rel = np.where(beta != 0.0, 100.0 * std / np.abs(beta), np.inf)
    return LsResult(beta=beta, std=std, rel_std_pct=rel, sigma=sigma,
                    condition_number=float(sv[0] / sv[-1]), rows=len(bw), covariance=cov)


def identify(rows: Sequence[Filtered]) -> LsResult:
    """Stack the filtered rows of each record and solve (weighted_least_squares)."""
    return weighted_least_squares(np.concatenate([f.Wf for f in rows]),
                                  np.concatenate([f.yf for f in rows]),
                                  np.concatenate([f.mask for f in rows]))


def rms(x: np.ndarray, axis=0) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


# ---------------------------------------------------------------------------- consistency
def pseudo_inertia(m, ms, J) -> np.ndarray:
    """Return the 4x4 pseudo-inertia [[tr(J)/2 I - J, MS], [MS^T, M]] of one body."""
    out = np.zeros((4, 4))
    out[:3, :3] = 0.5 * np.trace(J) * np.eye(3) - J
    out[:3, 3] = ms
    out[3, :3] = ms
    out[3, 3] = m
    return out


def consistent_standard(P: np.ndarray, beta: np.ndarray, beta_std: np.ndarray,
                        phi_prior: np.ndarray, n_bodies: int, fixed_zero: Sequence[int] = (),
                        prior_weight: float = 1e-4, nonneg: Sequence[int] = ()
                        ) -> Tuple[np.ndarray, str]:
    """
    Return (phi, solver note): a physically consistent standard set close to beta.

    Variables phi (n,): bodies first (10 each: M MX MY MZ XX XY XZ YY YZ ZZ), then the rest.
    minimise |(P phi - beta) / beta_std|^2 + prior_weight * |(phi - phi_prior) / scale|^2
    subject to each body's pseudo-inertia >= 0, phi[nonneg] >= 0, phi[fixed_zero] = 0.
    scale: per parameter max(|phi_prior|, 1e-3 of the largest of its kind). cvxpy (SCS or
    Clarabel, whichever is installed).
    """
    import cvxpy as cp
    n = P.shape[1]
    phi = cp.Variable(n)
    scale = np.maximum(np.abs(phi_prior), 1e-3 * max(np.abs(phi_prior).max(), 1e-12))
    std = np.maximum(np.asarray(beta_std, dtype=float), 1e-9 * (np.abs(beta) + 1e-9))
    cost = cp.sum_squares(cp.multiply(1.0 / std, P @ phi - beta)) \
        + prior_weight * cp.sum_squares(cp.multiply(1.0 / scale, phi - phi_prior))
    cons = []
    for b in range(n_bodies):
        o = 10 * b
        m, mx, my, mz = phi[o], phi[o + 1], phi[o + 2], phi[o + 3]
        xx, xy, xz, yy, yz, zz = (phi[o + 4 + i] for i in range(6))
        half = 0.5 * (xx + yy + zz)
        S = cp.bmat([[half - xx, -xy, -xz, mx],
                     [-xy, half - yy, -yz, my],
                     [-xz, -yz, half - zz, mz],
                     [mx, my, mz, m]])
        # a margin inside the cone where the prior body has one (a tube), none where the prior
        # is degenerate (point masses on a line: a pseudo-inertia of rank < 4)
        pr = phi_prior[o:o + 10]
        Jp = np.array([[pr[4], pr[5], pr[6]], [pr[5], pr[7], pr[8]], [pr[6], pr[8], pr[9]]])
        eps = max(0.0, 1e-3 * float(np.linalg.eigvalsh(pseudo_inertia(pr[0], pr[1:4], Jp))[0]))
        cons.append(0.5 * (S + S.T) >> eps * np.eye(4))
    if len(nonneg):
        cons.append(phi[list(nonneg)] >= 0)
    if len(fixed_zero):
        cons.append(phi[list(fixed_zero)] == 0)
    prob = cp.Problem(cp.Minimize(cost), cons)
    solvers = [s for s in ('CLARABEL', 'SCS') if s in cp.installed_solvers()]
    if not solvers:
        raise RuntimeError('cvxpy has no SDP solver (Clarabel or SCS) installed')
    prob.solve(solver=solvers[0])
    if phi.value is None or prob.status not in ('optimal', 'optimal_inaccurate'):
        raise RuntimeError(f'physical-consistency SDP: {prob.status}')
    out = np.asarray(phi.value, dtype=float)
    out[list(fixed_zero)] = 0.0
    out[list(nonneg)] = np.maximum(out[list(nonneg)], 0.0)
    for b in range(n_bodies):
        _round_onto_line(out[10 * b:10 * b + 10])
    return out, f'cvxpy {cp.__version__} SDP ({solvers[0]}, {prob.status})'


def _round_onto_line(v):
    """
    Make a body of point masses on a line exact (in place) when the solver left it 1e-9 off.

    A diagonal inertia with one zero moment and no first moment across (the prior's two motors
    on y1) is consistent only with the two other moments equal: the SDP returns them equal to
    its accuracy, this sets them to their mean (the config check allows 1e-12).
    """
    J = np.array([[v[4], v[5], v[6]], [v[5], v[7], v[8]], [v[6], v[8], v[9]]])
    if v[5] or v[6] or v[8]:
        return
    d = np.diag(J)
    zeros = np.flatnonzero(d == 0.0)
    if len(zeros) == 1:
        i, k = [x for x in range(3) if x != zeros[0]]
        if abs(d[i] - d[k]) <= 1e-6 * max(abs(d[i]), abs(d[k]), 1e-12):
            m = 0.5 * (d[i] + d[k])
            v[4 + (0, 3, 5)[i]] = m
            v[4 + (0, 3, 5)[k]] = m


# ---------------------------------------------------------------------------- the arm
PAYLOAD_NAMES = ('M4', 'MX4', 'MY4', 'MZ4')      # the payload: body 4's mass and first moments


@dataclass(frozen=True)
class ArmIdentification:
    """
    The identified arm.

    beta (r,) the base parameters in the loaded condition (the working arm) with std (r,) and
    rel_std_pct; payload (4,) M4, MX4, MY4, MZ4 and payload_std, from the difference between
    the records without and with the payload (None without unloaded records); ls: the
    least-squares result (unknowns: beta of the unloaded arm, then the payload when unloaded
    records are given); delay_s: the torque delay found (estimate_delay).
    """

    base: object
    beta: np.ndarray
    std: np.ndarray
    rel_std_pct: np.ndarray
    payload: Optional[np.ndarray]
    payload_std: Optional[np.ndarray]
    ls: LsResult
    delay_s: float
    condition_number: float


def identify_arm(robot, base, loaded: Sequence[Prepared], unloaded: Sequence[Prepared] = (),
                 cond_max: float = COND_MAX, progress: Optional[Callable[[str], None]] = None
                 ) -> ArmIdentification:
    """
    Identify the base parameters (and the payload) of the arm (module doc).

    loaded: records with the payload on; unloaded: records of the same arm without it. With
    unloaded records the unknowns are beta_0 (arm alone) and the payload phi_p (PAYLOAD_NAMES):
    unloaded rows W_b beta_0, loaded rows W_b (beta_0 + P_p phi_p), P_p the columns of the base
    map of the payload parameters; the payload is then separated from body 3, which it is not
    in one experiment (a point on the roll axis at O4 weighs exactly like a part of body 3).
    ValueError with what is wrong when the excitation is too poor (cond > cond_max).
    """
    from .regressor import Regressor, STANDARD_NAMES
    reg = Regressor(robot)
    say = progress or (lambda text: None)
    pay_cols = [STANDARD_NAMES.index(n) for n in PAYLOAD_NAMES]
    Pp = base.P[:, pay_cols]                                       # (r, 4)
    r = base.count
    with_unloaded = len(unloaded) > 0

    def regressor_loaded(q, qd, qdd):
        Wb = base.columns(reg.matrix(q, qd, qdd))
        return np.concatenate([Wb, Wb @ Pp], axis=2) if with_unloaded else Wb

    def regressor_unloaded(q, qd, qdd):
        Wb = base.columns(reg.matrix(q, qd, qdd))
        return np.concatenate([Wb, np.zeros(Wb.shape[:2] + (4,))], axis=2)

    say(f'identification: regressor of {len(loaded)} loaded and {len(unloaded)} unloaded '
        f'record(s)')
    rows = [filtered_rows(p, regressor_loaded) for p in loaded] + \
        [filtered_rows(p, regressor_unloaded) for p in unloaded]
    # the regressor of the base parameters alone decides whether the excitation is enough
    Wb = np.concatenate([f.Wf[..., :r] for f in rows]).reshape(-1, r)
    cond = float(np.linalg.cond(Wb))
    if not cond <= cond_max:
        raise ValueError(f'too little excitation: cond(W) = {cond:.3g} > {cond_max:g} (the '
                         f'records do not move every joint enough to tell the {r} base '
                         f'parameters apart)')
    delay, rows = estimate_delay(rows)
    say(f'identification: torque delay {delay * 1e3:+.1f} ms (best fit)')
    res = identify(rows)
    if with_unloaded:
        T = np.hstack([np.eye(r), Pp])                             # beta_1 = beta_0 + Pp phi_p
        beta = T @ res.beta
        cov = T @ res.covariance @ T.T
        payload, payload_std = res.beta[r:], np.sqrt(np.diag(res.covariance)[r:])
    else:
        beta, cov = res.beta, res.covariance
        payload = payload_std = None
    std = np.sqrt(np.diag(cov))
    with np.errstate(divide='ignore', invalid='ignore'):
        rel = np.where(beta != 0.0, 100.0 * std / np.abs(beta), np.inf)
    return ArmIdentification(base, beta, std, rel, payload, payload_std, res, delay, cond)


def validation_rows(robot, base, p: Prepared, delay_s: float = 0.0) -> Filtered:
    """
    Return the base-regressor rows of a held-out record at the full rate.

    The predicted torque of base parameters beta is ``rows.Wf @ beta``, to compare with the
    measured ``rows.yf`` (both through the same filter) on the rows where ``rows.mask`` holds
    (away from the gaps in the stamps). The Coulomb term of a joint slower than
    MIN_SPEED_RAD_S is taken proportional to its speed (at rest its measured velocity is
    noise, whose sign says nothing).
    """
    from .regressor import Regressor
    reg = Regressor(robot)

    def rows_of(q, qd, qdd):
        return base.columns(reg.matrix(q, qd, qdd, MIN_SPEED_RAD_S))

    f = filtered_rows(p, rows_of, decimate=1, min_speed_rad_s=0.0)
    return delayed(f, delay_s) if delay_s else f


def consistent_arm(robot, ident: ArmIdentification) -> Tuple[np.ndarray, str]:
    """
    Return (phi (72,), note): physically consistent standard parameters of the identified arm.

    consistent_standard on the loaded beta, with the payload estimate (if any) as extra
    observations of M4..MZ4, the nominal model as the prior; the parameters the generated
    dynamics hard-code as 0 (_dynamics_generated.ZERO_PARAMETERS) kept 0, so that the fast
    path still applies; rotor inertias and friction >= 0.
    """
    from . import _dynamics_generated as gen
    from .regressor import N_STANDARD, STANDARD_NAMES, standard_vector
    base = ident.base
    P, beta, std = base.P, ident.beta, ident.std
    if ident.payload is not None:
        E = np.zeros((4, N_STANDARD))
        for i, n in enumerate(PAYLOAD_NAMES):
            E[i, STANDARD_NAMES.index(n)] = 1.0
        P = np.vstack([P, E])
        beta = np.concatenate([beta, ident.payload])
        std = np.concatenate([std, ident.payload_std])
    zero = [k for k, n in enumerate(STANDARD_NAMES) if n in gen.ZERO_PARAMETERS]
    nonneg = list(range(60, N_STANDARD))
    prior = standard_vector(robot.dynamics.model)
    return consistent_standard(P, beta, std, prior, 6, fixed_zero=zero, nonneg=nonneg)


def identified_config(nominal: dict, phi: np.ndarray, gear_ratios: Sequence[float]) -> dict:
    """
    Return a robot config (the nominal one's dict) with the identified standard parameters.

    design.standard_parameters.body1..6 from phi (72,), and per drive the rotor inertia
    (Ia / gear_ratio^2) and the friction. The result is what load_robot reads.
    """
    import copy
    from .description import MOTOR_JOINTS
    cfg = copy.deepcopy(nominal)
    design = cfg['design']
    sp = {}
    for b in range(6):
        v = [float(x) for x in phi[10 * b:10 * b + 10]]
        sp[f'body{b + 1}'] = {'mass_kg': v[0], 'first_moment_kg_m': v[1:4],
                              'inertia_kg_m2': v[4:10]}
    design['standard_parameters'] = sp
    for k, joint in enumerate(MOTOR_JOINTS):
        ia, fs, fv = (float(x) for x in phi[60 + 3 * k:63 + 3 * k])
        d = design['drives'][joint]
        d['rotor_inertia_kg_m2'] = ia / float(gear_ratios[k]) ** 2
        d['coulomb_friction_nm'] = fs
        d['viscous_friction_nm_s_rad'] = fv
    return cfg
