"""The integrator's inner loop, compiled with numba (no Python objects inside).

State: complex modal coordinates z of the first-order system linearised at the static point.
Each internal step of length h solves ż = λ z + g(t) exactly for g the polynomial through the last
q input nodes (exponential Adams, order q = 4 by default; see advance_block):
    predictor  z⁺ = e^{λh} z + Σ_j Wp_j g_{n−j},   corrector  z⁺ = e^{λh} z + Wc_0 g_{n+1} + Σ_j Wc_{j+1} g_{n−j},
W = ∫₀ʰ e^{λ(h−s)} ℓ_j(s) ds (Lagrange basis ℓ_j), one corrector after evaluating the nonlinear residual
at the predicted state (PEC); order 2 while a contact is far from its linearisation (impacts, loss
of contact, backlash) and for q steps after. g = L·r is the modal projection of the residual channel forces r:
everything the linear part does not already hold — roller contacts beyond their linearisation,
the wheel-rail Hertz law, the mesh-stiffness variation, defects, random force, eccentricity, and the
creep damping at the true speed beyond the basis's (creep channels, from the predicted state's velocities).
The mesh channel is split off (advance_block): its input over a step comes from its values at sub-nodes,
the known k_m(t) times the interpolated mesh deflection, so one step per 20 kHz sample suffices.
The contact laws compiled here are defined in loco_vib/model (bearing_contact, wheel_rail, gear_mesh);
test/test_contact_laws.py holds them equal at random states.
"""
import math

import numba
import numpy as np

TWO_PI = 2.0 * math.pi
# No 'contract' in either set: with it the fused multiply-adds, and so the rounding, differed between a
# process that compiled the kernels and one that loaded them from numba's cache, and one seed gave two
# bags (one ADC step on ~1 % of the samples at constant speed, up to 0.7 m/s² on a scenario where a
# fine-step decision flipped; test_reproducibility.py). Without it the kernels cost ~3-5 % more CPU.
_APPROX = {'afn'}      # faster log/exp/trig in the contact laws (~1 ulp); keeps NaN/inf semantics
_FAST = {'reassoc'}    # lets LLVM vectorise the reductions; keeps NaN/inf semantics


@numba.njit(cache=True, nogil=True)
def _wrap(a):
    """Angle to [−π, π)."""
    return (a + math.pi) % TWO_PI - math.pi


ROOT_START_TOLERANCE = 0.02     # |x⁹ − δ| below this fraction of δ: two Newton steps from x reach ~2e-9


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model='numpy')   # x = 0 gives inf, not an exception
def _roller_sums(delta, tc, ts, N, root):
    """Σq, Σq cos, Σq sin over the rollers of one row, q = δ^(10/9) = δ·x with x = δ^(1/9) (δ = delta[0, :N]).

    x comes from two Newton steps x ← (8x + δ/x⁸)/9 started at the roller's x of the last evaluation
    (``root``, updated in place): δ moves little from one internal step to the next, so the start is within
    ROOT_START_TOLERANCE and the result is within ~2e-9 of the exact root, in a loop without branches or
    library calls that the compiler vectorises. Rollers without a close start (entering the load zone, a
    root of 0, an impact) get the exact δ·exp(ln δ / 9) in a second pass (delta[1] flags them). Unloaded
    rollers (δ ≤ 0) carry nothing and forget their root.
    """
    sq = 0.0
    sc = 0.0
    ss = 0.0
    nbad = 0
    for j in range(N):
        d = delta[0, j]
        x = root[j]
        x8 = x * x
        x8 = x8 * x8
        x8 = x8 * x8
        good = (d > 0.0) & (abs(x8 * x - d) < ROOT_START_TOLERANCE * d)
        x = (8.0 * x + d / x8) * (1.0 / 9.0)
        x8 = x * x
        x8 = x8 * x8
        x8 = x8 * x8
        x = (8.0 * x + d / x8) * (1.0 / 9.0)
        x = x if good else 0.0
        root[j] = x
        q = d * x
        sq += q
        sc += q * tc[j]
        ss += q * ts[j]
        bad = (d > 0.0) & (not good)
        delta[1, j] = 1.0 if bad else 0.0
        nbad += 1 if bad else 0
    if nbad:
        for j in range(N):
            if delta[1, j] != 0.0:
                d = delta[0, j]
                x = math.exp(math.log(d) / 9.0)
                root[j] = x
                q = d * x
                sq += q
                sc += q * tc[j]
                ss += q * ts[j]
    return sq, sc, ss


@numba.njit(cache=True, nogil=True, fastmath=_APPROX, inline='always')
def _cosine_dent(offset, depth, halfwidth):
    """Depth (m) of a raised-cosine dent, ``depth`` (m) deep at its centre and ``halfwidth`` wide on either side,
    at ``offset`` from the centre (rad or m, as halfwidth); 0 outside. The shape of every defect here: race
    spalls, a roller's spall, a wheel flat, the relative stiffness loss of a cracked tooth."""
    if abs(offset) < halfwidth:
        return depth * 0.5 * (1.0 + math.cos(math.pi * offset / halfwidth))
    return 0.0


@numba.njit(cache=True, nogil=True, fastmath=_APPROX)
def _subtract_defects(delta, b, row, N, cage, theta_inner, bdef, btab):
    """Take the depth of bearing b's defects under each roller off its deflection delta[0, :N] (m) in row ``row``.

    cage, theta_inner: cage and inner-ring (shaft) angle (rad). An outer-race spall sits at a fixed angle, an
    inner-race one turns with the shaft, a roller spall (row 0, roller bdef[b, 7]) meets the outer race at spin
    angle 0 and the inner at π. bdef row layout: see bearing_residual."""
    od, oa, ohw = bdef[b, 0], bdef[b, 1], bdef[b, 2]
    idp, ia0, ihw = bdef[b, 3], bdef[b, 4], bdef[b, 5]
    rd, rj, rhw, rspin = bdef[b, 6], int(bdef[b, 7]), bdef[b, 8], bdef[b, 9]
    for j in range(N):
        phi = cage + btab[b, 2, j]
        if od > 0.0:
            delta[0, j] -= _cosine_dent(_wrap(phi - oa), od, ohw)
        if idp > 0.0:
            delta[0, j] -= _cosine_dent(_wrap(phi - ia0 - theta_inner), idp, ihw)
        if rd > 0.0 and j == rj and row == 0:
            spin = rspin * (theta_inner - cage)
            for face in range(2):
                delta[0, j] -= _cosine_dent(_wrap(spin - face * math.pi), rd, rhw)


@numba.njit(cache=True, nogil=True, fastmath=_APPROX)
def bearing_residual(b, y, cage, C, S, theta_inner, bp, bdef, btab, delta, r, forces_out, root):
    """Residual force (5 channels: u_x, u_y, u_z, θ_y, θ_z on the inner ring) of bearing b into r.

    Adds the rollers' contact force (N, N·m) less the static one to r[ch:ch + 5] and its vertical part (N) to
    forces_out[b]; returns 1 when the radial force moved by more than 30 % of the static load (an impact: far
    from the linearisation), else 0. y: channel displacements (m, rad).

    bp row layout: [N, rows, alpha, row_spacing, pitch_radius, K_b, clearance, ch0,
                    ds_x, ds_y, ds_z, ds_ry, ds_rz, fs_x, fs_y, fs_z, fs_ry, fs_rz, roller_diameter,
                    shaft, cage_ratio, cos(alpha), sin(alpha)]
    bdef row: [outer_depth, outer_angle, outer_halfwidth, inner_depth, inner_angle0, inner_halfwidth,
               roller_depth, roller_index, roller_halfwidth, roller_spin_ratio]
    btab (nb, 3, N_max): cos and sin of the roller positions relative to the cage, and the positions
    themselves (rad): j·2π/N plus the roller's slip offset.
    C, S: cos and sin of the cage angle. delta: scratch (2, ≥ N). root (nb, 2, N_max): each roller's δ^(1/9)
    from the last evaluation (0: none), updated in place (see _roller_sums).
    Kt (5×5 linear tangent) is applied by the caller.

    Roller j at φ_j = cage + j·2π/N of row σ deflects
        δ_j = σ sinα u_x − c cosα + cosα (cosφ_j u_y + sinφ_j u_z) + e (cosφ_j θ_z − sinφ_j θ_y)
            = base + P cos(j·2π/N) + Q sin(j·2π/N)
    (P, Q: the radial/tilt terms rotated into the cage frame), so the roller loop needs no trigonometry
    and its sums Σq, Σq cos, Σq sin rotate back with the cage angle.
    """
    ch = int(bp[b, 7])
    ux = bp[b, 8] + y[ch]
    uy = bp[b, 9] + y[ch + 1]
    uz = bp[b, 10] + y[ch + 2]
    ry = bp[b, 11] + y[ch + 3]
    rz = bp[b, 12] + y[ch + 4]
    fx = 0.0
    fy = 0.0
    fz = 0.0
    my = 0.0
    mz = 0.0
    qsum_z = 0.0
    N = int(bp[b, 0])
    rows = int(bp[b, 1])
    R = bp[b, 4]
    Kb = bp[b, 5]
    ca = bp[b, 21]
    sa = bp[b, 22]
    tc = btab[b, 0]
    ts = btab[b, 1]
    defects = bdef[b, 0] > 0.0 or bdef[b, 3] > 0.0 or bdef[b, 6] > 0.0
    # the row loop stays here, not in a helper per row: that one's arrays cost a reference-count pair per
    # call (8 per step), ~5 % of the step at 3200 rpm
    for row in range(rows):
        sigma = 1.0 if row == 0 else -1.0
        a = 0.0
        if rows == 2:
            a = 0.5 * bp[b, 3] if row == 0 else -0.5 * bp[b, 3]
        e = a * ca - R * sigma * sa               # the row's moment arm for the tilt
        base = sigma * sa * ux - bp[b, 6] * ca
        A = ca * uy + e * rz
        B = ca * uz - e * ry
        P = A * C + B * S                          # the radial/tilt terms in the cage frame
        Q = B * C - A * S
        for j in range(N):
            delta[0, j] = base + P * tc[j] + Q * ts[j]
        if defects:
            _subtract_defects(delta, b, row, N, cage, theta_inner, bdef, btab)
        sq, sc, ss = _roller_sums(delta, tc, ts, N, root[b, row])
        qc = Kb * (C * sc - S * ss)                # Σ q cos φ_j
        qs = Kb * (S * sc + C * ss)                # Σ q sin φ_j
        fx -= Kb * sq * sigma * sa
        fy -= ca * qc
        fz -= ca * qs
        my += e * qs
        mz -= e * qc
        qsum_z += ca * qs
    r[ch] += fx - bp[b, 13]
    r[ch + 1] += fy - bp[b, 14]
    r[ch + 2] += fz - bp[b, 15]
    r[ch + 3] += my - bp[b, 16]
    r[ch + 4] += mz - bp[b, 17]
    forces_out[b] = qsum_z
    # far from the linearisation (impacts): the radial force moved by more than 30 % of the static load
    fs = math.sqrt(bp[b, 14] ** 2 + bp[b, 15] ** 2)
    return 1 if math.sqrt((fy - bp[b, 14]) ** 2 + (fz - bp[b, 15]) ** 2) > 0.3 * fs else 0


@numba.njit(cache=True, nogil=True, fastmath=_APPROX)
def residual(y, k, theta, omega, rail, frand, bp, bdef, Kt, wp, mp, ep, btab, cin, r, forces_out):
    """residual_into with its own roller scratch (see there)."""
    return residual_into(y, k, theta, omega, rail, frand, bp, bdef, Kt, wp, mp, ep, btab, cin, r, forces_out,
                         np.empty((2, btab.shape[2])), np.zeros((bp.shape[0], 2, btab.shape[2])))


@numba.njit(cache=True, nogil=True, fastmath=_APPROX, inline='always')
def _bearings_into(y, k, theta, bp, bdef, Kt, btab, r, forces_out, delta, root):
    """Every bearing's residual into r: its roller force less the static one (bearing_residual) less the
    linear part −Kt·y that the basis already holds (Kt (nb, 5, 5), N/m and N·m/rad). Returns 1 when one is far
    from its linearisation. The cage angle is the shaft's times the cage ratio plus the bearing's slip phase
    (theta row 2 + b, when present)."""
    lost = 0
    cage_prev = math.nan
    C = S = 0.0
    for b in range(bp.shape[0]):
        sh = int(bp[b, 19])
        cage = bp[b, 20] * theta[sh, k]
        if theta.shape[0] > 2 + b:
            cage += theta[2 + b, k]        # roller slip: the cage's random phase
        if cage != cage_prev:              # bearings of one shaft share the cage angle
            C, S = math.cos(cage), math.sin(cage)
            cage_prev = cage
        lost |= bearing_residual(b, y, cage, C, S, theta[sh, k], bp, bdef, btab, delta, r, forces_out, root)
        ch = int(bp[b, 7])
        for i in range(5):
            acc = 0.0
            for j in range(5):
                acc += Kt[b, i, j] * y[ch + j]
            r[ch + i] += acc
    return lost


@numba.njit(cache=True, nogil=True, fastmath=_APPROX, inline='always')
def _wheels_into(y, k, theta, rail, frand, wp, r, forces_out, first):
    """The wheel-rail Hertz residual F(δ) − F_s + k_t·y plus the random force (N) of each wheel into r, its
    contact force into forces_out[first + w]; returns 1 when a wheel is off the rail or in a hard impact
    (force outside 0.7-1.3 of static). δ = rail height − wheel height − tread gap (m): a flat's dip, and a
    polygon's −A·cos(N·θ + φ) (θ wrapped first, as wheel_rail.polygon_gap); wp: see residual_into."""
    lost = 0
    for w in range(wp.shape[0]):
        ch = int(wp[w, 0])
        G = wp[w, 1]
        uz = wp[w, 2] + y[ch]
        gap = 0.0
        if wp[w, 6] > 0.0:
            gap = _cosine_dent(wp[w, 5] * _wrap(theta[1, k] - wp[w, 8]), wp[w, 6], 0.5 * wp[w, 7])
        if wp[w, 9] > 0.0:
            gap -= wp[w, 9] * math.cos(wp[w, 10] * _wrap(theta[1, k]) + wp[w, 11])
        dw = rail[w, k] - uz - gap
        F = 0.0
        if dw > 0.0:
            x = dw / G
            F = x * math.sqrt(x)
        if F < 0.7 * wp[w, 3] or F > 1.3 * wp[w, 3]:
            lost = 1                    # far from the linearisation: contact lost or a hard impact
        r[ch] += F - wp[w, 3] + wp[w, 4] * y[ch] + frand[w, k]
        forces_out[first + w] = F + frand[w, k]
    return lost


@numba.njit(cache=True, nogil=True, fastmath=_APPROX, inline='always')
def _input_forces_into(k, theta, omega, ep, cin, r):
    """The state-independent channel forces into r: each eccentric gear's unbalance m·e·ω² (N) along its
    rotating direction, and the constant inputs cin (a torque set-point beyond the linearisation's)."""
    for i in range(ep.shape[0]):
        sh = int(ep[i, 3])
        ang = theta[sh, k] + ep[i, 4]
        f = ep[i, 2] * omega[sh, k] * omega[sh, k]
        r[int(ep[i, 0])] += f * math.cos(ang)
        r[int(ep[i, 1])] += f * math.sin(ang)
    for i in range(cin.shape[0]):
        r[int(cin[i, 0])] += cin[i, 1]


@numba.njit(cache=True, nogil=True, fastmath=_APPROX)
def residual_into(y, k, theta, omega, rail, frand, bp, bdef, Kt, wp, mp, ep, btab, cin, r, forces_out, delta, root):
    """All residual channel forces r at internal grid index k, from channel displacements y.

    Returns 1 when a contact force is more than 30 % away from its static value (a wheel off the rail,
    an impact): the residual then carries a stiff part of the contact law explicitly and the
    integrator lowers its order while that lasts. Else 0.

    theta/omega: (2, n) angles/speeds of (motor shaft, axle); theta rows 2 + b (when present): the cage slip
    phase of bearing b (rad, added to its kinematic cage angle); rail/frand: (2, n) per wheel.
    wp rows: [ch, G, u_s, F_s, k_t, radius, flat_depth, flat_length, flat_angle, polygon_amplitude, polygon_order,
             polygon_phase]  (m, rad; TreadProfile)
    mp: [ch, k_mean, Aq_s, z1, crack_loss, crack_angle, crack_halfwidth, te_amp, n_harm, a_1..a_H, b_1..b_H,
        backlash]  (mesh force −k_m(t)·g(δ), δ = A q − e(t); g(δ) = δ, 0 in the backlash, δ + b on the back flank)
    ep rows: [ch_y, ch_z, m·e, shaft, phase]
    btab: roller angle table (see bearing_residual); cin rows: [ch, force], constant inputs (the drive
    torque beyond the linearisation's while a new static point is being prepared); delta: roller scratch
    (2, btab.shape[2]) (allocated once by the caller); root (nb, 2, btab.shape[2]): the rollers' δ^(1/9) of the
    last evaluation (zeros: none; see _roller_sums).
    forces_out (nb + nw + 1,): each bearing's vertical roller load, each wheel's normal force, the mesh force (N).
    """
    nb = bp.shape[0]
    for i in range(r.shape[0]):
        r[i] = 0.0
    lost = _bearings_into(y, k, theta, bp, bdef, Kt, btab, r, forces_out, delta, root)
    lost |= _wheels_into(y, k, theta, rail, frand, wp, r, forces_out, nb)
    ch = int(mp[0])
    rm, F, lm = mesh_residual(y[ch], theta[0, k], mp)
    r[ch] += rm
    lost |= lm
    forces_out[nb + wp.shape[0]] = F
    _input_forces_into(k, theta, omega, ep, cin, r)
    return lost


@numba.njit(cache=True, nogil=True, fastmath=_APPROX)
def mesh_residual(y_mesh, theta_pinion, mp):
    """Mesh channel residual −(k_m(t) − k_mean)(A q) + k_m(t) e(t) at mesh deflection channel value y_mesh (m)
    and pinion-shaft angle theta_pinion (rad). Returns (residual N, mesh force −k_m·g(δ) N, lost: 1 when the
    teeth are apart or on the back flank). mp: see residual."""
    kmean = mp[1]
    Aq = mp[2] + y_mesh
    phase = mp[3] * theta_pinion
    H = int(mp[8])
    rel = 1.0
    c1, s1 = math.cos(phase), math.sin(phase)
    ch_, sh_ = c1, s1                     # cos, sin of (h+1)·phase by rotation
    for h in range(H):
        rel += mp[9 + h] * ch_ + mp[9 + H + h] * sh_
        ch_, sh_ = ch_ * c1 - sh_ * s1, sh_ * c1 + ch_ * s1
    if mp[4] > 0.0:
        rel *= 1.0 - _cosine_dent(_wrap(theta_pinion - mp[5]), mp[4], mp[6])   # a cracked tooth in mesh
    km = kmean * rel
    d = Aq - mp[7] * s1                    # mesh deflection along the line of action (minus the transmission error)
    g = d
    lost = 0
    backlash = mp[9 + 2 * H]
    if backlash > 0.0 and d < 0.0:
        lost = 1                           # a contact far from its linearisation
        g = d + backlash if d < -backlash else 0.0
    F = -km * g
    return F + kmean * Aq, F, lost          # beyond the linear part −k_mean·(A q)



@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _project_out(Cr, Ci, zr, zi, D, rv, y):
    """y = Re(C z) + D r, with C = Cr + i·Ci. The modal sum runs in the modal arrays' precision
    (float32 or float64), the feedthrough D r in float64."""
    for i in range(y.shape[0]):
        acc = Cr[i, 0] * zr[0] - Ci[i, 0] * zi[0]
        for m in range(1, zr.shape[0]):
            acc += Cr[i, m] * zr[m] - Ci[i, m] * zi[m]
        out = np.float64(acc)
        for j in range(rv.shape[0]):
            out += D[i, j] * rv[j]
        y[i] = out


@numba.njit(cache=True, nogil=True)
def _lagrange_at(nodes, x):
    """Lagrange basis values ℓ_j(x) (j over nodes)."""
    out = np.ones(nodes.shape[0])
    for j in range(nodes.shape[0]):
        for m in range(nodes.shape[0]):
            if m != j:
                out[j] *= (x - nodes[m]) / (nodes[j] - nodes[m])
    return out


@numba.njit(cache=True, nogil=True)
def _subnode_tables(M, q):
    """Interpolation weights (4, M + 1, q) of the mesh deflection at the sub-nodes s = i/M (in steps) of a step:
    [0] predictor (nodes 0, −1, …, −(q−1)), [1] corrector (nodes 1, 0, …, −(q−2)), [2], [3] the same at order 2."""
    tab = np.zeros((4, M + 1, q))
    for i in range(M + 1):
        x = i / max(M, 1)
        for t in range(4):
            qq = q if t < 2 else min(2, q)
            nodes = np.empty(qq)
            for j in range(qq):
                nodes[j] = -j if t % 2 == 0 else (1.0 if j == 0 else 1.0 - j)
            tab[t, i, :qq] = _lagrange_at(nodes, x)
    return tab


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _add_mesh_input(zr, zi, Wmr, Wmi, fsub):
    """z += Σ_i Wm[i]·f_i: the mesh channel's input over one step from its values at the sub-nodes."""
    for i in range(Wmr.shape[0]):
        f = fsub[i]
        for m in range(zr.shape[0]):
            zr[m] += Wmr[i, m] * f
            zi[m] += Wmi[i, m] * f


@numba.njit(cache=True, nogil=True)
def _mesh_subnodes(tab, yh, y_new, th0, th1, mp, f0, f_end, fsub):
    """Mesh residual at the sub-nodes of a step into fsub (len M + 1, float of the modal part): f0 at the
    step start, the deflection interpolated by ``tab`` (M + 1, q) through (y_new,) yh[0], yh[1], … in between,
    f_end at the end (or evaluated when f_end is NaN: the predictor). Returns (end value, lost)."""
    M = fsub.shape[0] - 1
    q = tab.shape[1]
    lost = 0
    fsub[0] = f0
    end = f_end
    for i in range(1, M + 1):
        if i == M and not math.isnan(f_end):
            fsub[M] = f_end
            break
        yv = 0.0
        if math.isnan(y_new):
            for j in range(q):
                yv += tab[i, j] * yh[j]
        else:
            yv = tab[i, 0] * y_new
            for j in range(1, q):
                yv += tab[i, j] * yh[j - 1]
        rm, _, lm = mesh_residual(yv, th0 + (i / M) * (th1 - th0), mp)
        lost |= lm
        fsub[i] = rm
        end = rm
    return end, lost


@numba.njit(cache=True, nogil=True)
def advance_block(zr, zi, ghr, ghi, rh, Er, Ei, Wpr, Wpi, Wcr, Wci, Wpr2, Wpi2, Wcr2, Wci2, Lr, Li, Cyr, Cyi, Dy,
                  Car, Cai, Da, Wmr, Wmi, Cvr, Cvi, nsub, nout, theta, omega, rail, frand, creep, bp, bdef, Kt, wp, mp,
                  ep, btab, cin, cvp, out_acc, out_forces, state, yh, root, vh, velocities, mode, max_acc):
    """Advance nout output samples of nsub internal steps each. Returns (samples done, calm).

    mode 0: run all samples; done = −1 if the state went bad (|output| above ``max_acc``, not finite, or a
    runaway modal state). mode 1 (the normal step of an adaptive run): stop at the first sample in which a
    contact leaves its linearisation or the state goes bad, and return done = 0 (the caller redoes the block
    at the fine step; stopping there saves the rest of the attempt). Whenever done < nout, every state
    array is back at the block's start (the one place that puts it back). calm: 1 when no contact left its
    linearisation in the block.

    Exponential Adams predictor-corrector of order q (q input nodes), complex modal state z = zr + i·zi:
        predictor  z⁺ = E z + Σ_j Wp[j]·g_{n−j}             (j = 0..q−1, extrapolated input)
        corrector  z⁺ = E z + Wc[0]·g_{n+1} + Σ_j Wc[j+1]·g_{n−j}
    gh (q, nm): projected residual history, row 0 = g_n; rh (q, nc): channel residual history
    (extrapolated for the static correction Dy). All updated in place. Weights are stored (q, nm).
    W*2: second-order weights (padded with zeros to q rows), used while a contact is lost and for
    q steps after (a non-smooth residual defeats high-order extrapolation); state[0] counts them down.
    out_acc (nout, n_out) gets Re(Ca z) + Da r at each output sample (before its steps). out_forces
    (nout + 1, nb + nw + 1): the contact forces (residual_into) at each sample's instant, the same as its
    accelerations: row 0 the caller's, those of the last evaluation before the block (at the block's first
    sample), and row n + 1 those of sample n's last step, which lands on sample n + 1's instant (their
    residual is the r of that sample's Da·r). Row nout carries over to the next block.

    Mesh split (Wm of M + 1 > 1 rows): the mesh channel's residual −(k_m(t) − k_mean)(A q) + k_m e varies
    with the mesh harmonics much faster than the other inputs, so it is left out of L (its column is zero
    there) and enters instead through its values at M + 1 equidistant sub-nodes of each step, weighted by
    Wm[i] = L_mesh·∫ e^{λ(h−s)} φ_i(s) ds (φ_i: piecewise polynomials through the sub-nodes). At a sub-node
    the known stiffness k_m(t) (shaft angle interpolated linearly) multiplies the mesh deflection interpolated
    through its node values yh (q,) (predictor: extrapolated from yh; corrector: through the predicted
    new value too). yh is updated in place; unused (any values) without the split. root: the rollers'
    δ^(1/9) carried from step to step (see _roller_sums; zeros at a start), updated in place.

    Creep channels (cvp rows [ch, c]: channel, Kalker coefficient × rolling speed, N): the creep damping
    beyond the basis's, r_ch = −c·creep[k]·v with v = Re(Cv z) the channel's velocity (m/s or rad/s) at
    the predicted state and creep (n,) = 1/V(t) − 1/V_basis (s/m) on the grid, so the effective creep
    damping follows the true rolling speed V(t) while the basis holds it at its own. vh (q, nv): v at the
    history nodes (row 0 the newest), updated in place (the caller re-expresses the creep channels' history
    in a new basis from it). velocities 0: creep is 0 throughout and the speed constant (no re-basing can
    need vh), so v is not projected and taken as 0.
    Precision: z, gh, E, W*, L, Cy and Ca may be float32 (all of one type; the linear part's arithmetic
    then runs at twice the SIMD width on half the cache traffic); rh, Dy, Da, the contact laws and the
    outputs stay float64.

    The small phases of a step are helpers inlined here (inline='always': compiled as part of this function,
    so with its floating-point flags, none, and the same rounding as written out in place; not inlined they
    cost ~10 %). The rest of the step stays in the loop: each array a helper takes costs a reference count
    increment and decrement per call once inlined, so helpers taking the whole state and basis (as tuples,
    or the predictor's and corrector's 15-20 arrays) made the step 5-15 % slower (measured on 2 loaded cores).
    """
    q = ghr.shape[0]
    split = Wmr.shape[0] > 1
    mch = int(mp[0])
    tab, fsub, scratch, y, rp, rn, rn_modal, zpr, zpi, zcr, zci, gnr, gni, vel, no_feed, ex, ex2 = \
        _work_arrays(zr, Lr, rh.shape[1], q, Wmr.shape[0] - 1, btab.shape[2], cvp.shape[0])
    history = (zr, zi, ghr, ghi, rh, yh, vh, root)
    start = _copy_history(history)     # the block's start, put back when an attempt stops early
    c0 = state[0]
    c1 = state[1]
    k = 0
    for n in range(nout):
        bad = _output_sample(Car, Cai, zr, zi, Da, rh[0], out_acc[n], max_acc)
        for _ in range(nsub):
            # predictor: the modal state at node k + 1, the residual extrapolated there (for the static correction)
            low = state[0] > 0
            if low:
                _predict(zr, zi, Er, Ei, Wpr2, Wpi2, Wcr2, Wci2, ghr, ghi, zpr, zpi, zcr, zci, min(2, q))
            else:
                _predict(zr, zi, Er, Ei, Wpr, Wpi, Wcr, Wci, ghr, ghi, zpr, zpi, zcr, zci, q)
            _extrapolate(ex2 if low else ex, rh, rp)
            if split:                  # the mesh channel's input over the step, its deflection extrapolated
                rp[mch], _ = _mesh_subnodes(tab[2 if low else 0], yh, math.nan, theta[0, k], theta[0, k + 1], mp,
                                            rh[0, mch], math.nan, fsub)
                _add_mesh_input(zpr, zpi, Wmr, Wmi, fsub)
            # the residual channel forces at the predicted state (channel displacements y with static correction)
            _project_out(Cyr, Cyi, zpr, zpi, Dy, rp, y[:Cyr.shape[0]])
            lost = residual_into(y, k + 1, theta, omega, rail, frand, bp, bdef, Kt, wp, mp, ep, btab, cin, rn,
                                 out_forces[n + 1], scratch, root)
            _creep_into(creep[k + 1], cvp, Cvr, Cvi, zpr, zpi, no_feed, rp[:0], velocities, vel, rn)
            for i in range(rn.shape[0]):
                rn_modal[i] = rn[i]
            _project_in(Lr, Li, rn_modal, gnr, gni)
            if split:                  # the mesh sub-nodes again, through the predicted deflection
                _, lm = _mesh_subnodes(tab[3 if low else 1], yh, y[mch], theta[0, k], theta[0, k + 1], mp,
                                       rh[0, mch], rn[mch], fsub)
                lost |= lm
            # corrector, then the new inputs onto the histories. A contact far from its linearisation starts
            # q + 1 order-2 steps (a non-smooth residual defeats the high-order extrapolation)
            if lost:
                state[0] = q + 1
                state[1] += 1
            if state[0] > 0:
                if not low:           # the corrector's known part was summed with the high-order weights
                    _history_sum(zr, zi, Er, Ei, Wcr2, Wci2, ghr, ghi, zcr, zci, min(2, q))
                _correct(zr, zi, Wcr2, Wci2, ghr, ghi, gnr, gni, zcr, zci)
                state[0] -= 1
            else:
                _correct(zr, zi, Wcr, Wci, ghr, ghi, gnr, gni, zcr, zci)
            if split:
                _add_mesh_input(zr, zi, Wmr, Wmi, fsub)
                _push(yh, y[mch])
            _push_row(rh, rn)
            _push_row(vh, vel)
            k += 1
        bad |= _runaway(zr, zi)
        if bad or (mode == 1 and state[1] > c1):
            _restore_history(history, start)
            state[0] = c0
            state[1] = c1
            return (0 if mode == 1 else -1), 0
    return nout, 1 if state[1] == c1 else 0


@numba.njit(cache=True, nogil=True, inline='always')
def _creep_into(creep_k, cvp, Cvr, Cvi, zpr, zpi, no_feed, no_r, velocities, vel, rn):
    """The creep channels' residual rn[ch] = −c·creep_k·v (N) at the predicted state: the Kalker damping at the
    true rolling speed beyond the basis's (creep_k = 1/V − 1/V_basis, s/m; cvp rows [ch, c]), with the channel
    velocities v = Re(Cv zp) (m/s, rad/s) into vel when ``velocities`` (else vel stays 0). no_feed (nv, 0),
    no_r (0,): an empty feedthrough, so v has no D·r part."""
    if velocities:
        _project_out(Cvr, Cvi, zpr, zpi, no_feed, no_r, vel)
    for i in range(cvp.shape[0]):
        rn[int(cvp[i, 0])] = -cvp[i, 1] * creep_k * vel[i]


@numba.njit(cache=True, nogil=True, inline='always')
def _work_arrays(zr, Lr, nc, q, M, n_rollers, nv):
    """Scratch of advance_block's steps, allocated once per block: (sub-node interpolation tables, sub-node inputs,
    roller scratch, channel displacements y, extrapolated residual rp, new residual rn and its copy in the
    modal precision, predicted state zp, the corrector's known part zc, new projected input gn, creep channel
    velocities, an empty feedthrough for them, extrapolation weights of order q and 2). Modal arrays in the state's precision."""
    tab = _subnode_tables(max(M, 1), q)
    fsub = np.zeros(max(M + 1, 1), Lr.dtype)
    ex, ex2 = _extrapolation_weights(q)
    return (tab, fsub, np.empty((2, n_rollers)), np.zeros(nc), np.empty(nc), np.empty(nc), np.empty(nc, Lr.dtype),
            np.empty_like(zr), np.empty_like(zr), np.empty_like(zr), np.empty_like(zr), np.empty_like(zr),
            np.empty_like(zr), np.zeros(nv), np.zeros((nv, 0)), ex, ex2)


@numba.njit(cache=True, nogil=True, inline='always')
def _extrapolation_weights(q):
    """Weights (q,) on the history rows (newest first, one step apart) that extrapolate a sequence one step
    ahead: the polynomial through all q nodes (order q), and the line through the newest two (order 2, the
    rest zeros). They give the residual at the predicted state's node, for its static correction."""
    ex = np.empty(q)
    for j in range(q):
        v = 1.0
        for m in range(q):
            if m != j:
                v *= (1.0 + m) / (m - j)
        ex[j] = v
    ex2 = np.zeros(q)
    ex2[0] = 2.0
    if q > 1:
        ex2[1] = -1.0
    return ex, ex2


@numba.njit(cache=True, nogil=True, inline='always')
def _extrapolate(weights, h, out):
    """out = Σ_j weights[j]·h[j] over the rows of the history h (q, n) (the sum in row order, for bit-stable results)."""
    for i in range(h.shape[1]):
        acc = 0.0
        for j in range(h.shape[0]):
            acc += weights[j] * h[j, i]
        out[i] = acc


@numba.njit(cache=True, nogil=True, inline='always')
def _push_row(h, row):
    """The history h (q, n) moves down one row (the oldest drops off) and ``row`` becomes row 0."""
    for j in range(h.shape[0] - 1, 0, -1):
        for i in range(h.shape[1]):
            h[j, i] = h[j - 1, i]
    for i in range(h.shape[1]):
        h[0, i] = row[i]


@numba.njit(cache=True, nogil=True, inline='always')
def _push(h, value):
    """The history h (q,) moves down one place and ``value`` becomes h[0]."""
    for j in range(h.shape[0] - 1, 0, -1):
        h[j] = h[j - 1]
    h[0] = value


@numba.njit(cache=True, nogil=True, inline='always')
def _output_sample(Car, Cai, zr, zi, Da, r, out, max_acc):
    """Output accelerations out = Re(Ca z) + Da·r (m/s²) of the current state, r the newest channel residual;
    returns True when one is above max_acc or not finite (the state went bad)."""
    _project_out(Car, Cai, zr, zi, Da, r, out)
    bad = False
    for i in range(out.shape[0]):
        if not abs(out[i]) <= max_acc:
            bad = True
    return bad


@numba.njit(cache=True, nogil=True, inline='always')
def _runaway(zr, zi):
    """True when a modal coordinate is not finite or beyond 1e30 (a diverging state, before it overflows)."""
    for m in range(zr.shape[0]):
        if not (abs(zr[m]) < 1e30 and abs(zi[m]) < 1e30):
            return True
    return False


@numba.njit(cache=True, nogil=True, inline='always')
def _copy_history(history):
    """Copies of the arrays of ``history`` (zr, zi, ghr, ghi, rh, yh, vh, root): a block's start."""
    zr, zi, ghr, ghi, rh, yh, vh, root = history
    return zr.copy(), zi.copy(), ghr.copy(), ghi.copy(), rh.copy(), yh.copy(), vh.copy(), root.copy()


@numba.njit(cache=True, nogil=True, inline='always')
def _restore_history(history, saved):
    """Put the arrays of ``history`` back to ``saved`` (_copy_history), in place."""
    zr, zi, ghr, ghi, rh, yh, vh, root = history
    szr, szi, sghr, sghi, srh, syh, svh, sroot = saved
    zr[:] = szr
    zi[:] = szi
    ghr[:] = sghr
    ghi[:] = sghi
    rh[:] = srh
    yh[:] = syh
    vh[:] = svh
    root[:] = sroot


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _predict(zr, zi, Er, Ei, Wpr, Wpi, Wcr, Wci, ghr, ghi, zpr, zpi, zcr, zci, nh):
    """Predicted state zp = E z + Σ_j Wp[j] g_{n−j}, and the corrector's known part zc (_history_sum), over
    the first ``nh`` history rows (the weights' rows beyond are zeros: order 2 skips them)."""
    nm = zr.shape[0]
    for m in range(nm):
        zpr[m] = Er[m] * zr[m] - Ei[m] * zi[m]
        zpi[m] = Er[m] * zi[m] + Ei[m] * zr[m]
    for j in range(nh):
        for m in range(nm):
            zpr[m] += Wpr[j, m] * ghr[j, m] - Wpi[j, m] * ghi[j, m]
            zpi[m] += Wpr[j, m] * ghi[j, m] + Wpi[j, m] * ghr[j, m]
    _history_sum(zr, zi, Er, Ei, Wcr, Wci, ghr, ghi, zcr, zci, nh)


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _history_sum(zr, zi, Er, Ei, Wcr, Wci, ghr, ghi, zcr, zci, nh):
    """zc = E z + Σ_j Wc[j+1] g_{n−j} (the corrector's known part, for other weights than predicted with),
    over the weights' first ``nh`` rows (the rest zeros)."""
    nm = zr.shape[0]
    for m in range(nm):
        zcr[m] = Er[m] * zr[m] - Ei[m] * zi[m]
        zci[m] = Er[m] * zi[m] + Ei[m] * zr[m]
    for j in range(nh - 1):
        for m in range(nm):
            zcr[m] += Wcr[j + 1, m] * ghr[j, m] - Wci[j + 1, m] * ghi[j, m]
            zci[m] += Wcr[j + 1, m] * ghi[j, m] + Wci[j + 1, m] * ghr[j, m]


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _project_in(LTr, LTi, rv, gr, gi):
    """g = L r for real r, stored transposed: L^T (nc, nm) = LTr + i·LTi (axpy over the modes vectorises).
    r in the precision of L (converted by the caller, so the loop has no conversions)."""
    nm = gr.shape[0]
    for m in range(nm):
        gr[m] = 0.0
        gi[m] = 0.0
    for j in range(rv.shape[0]):
        rj = rv[j]
        if rj == 0.0:                   # input-only channels idle (drive torque at its linearisation)
            continue
        for m in range(nm):
            gr[m] += LTr[j, m] * rj
            gi[m] += LTi[j, m] * rj


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _correct(zr, zi, Wr, Wi, ghr, ghi, gnr, gni, zcr, zci):
    """z⁺ = zc + Wc[0] g_{n+1}; the history moves down one row and g_{n+1} becomes row 0."""
    nm = zr.shape[0]
    q = ghr.shape[0]
    for m in range(nm):
        zr[m] = zcr[m] + Wr[0, m] * gnr[m] - Wi[0, m] * gni[m]
        zi[m] = zci[m] + Wr[0, m] * gni[m] + Wi[0, m] * gnr[m]
    for j in range(q - 1, 0, -1):
        for m in range(nm):
            ghr[j, m] = ghr[j - 1, m]
            ghi[j, m] = ghi[j - 1, m]
    for m in range(nm):
        ghr[0, m] = gnr[m]
        ghi[0, m] = gni[m]
