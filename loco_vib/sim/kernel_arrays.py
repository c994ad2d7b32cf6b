"""The arrays advance_block consumes from a modal basis (its ``kernel`` tuple), in their precision (issue 16).

One place that packs them, so the basis construction (integrator._compute_basis, or any other reduction)
only hands over the modal quantities: eigenvalues, input/output projections and the static correction.
"""
import numpy as np


def exponential_adams_weights(lam, h, order):
    """Weights (Wp, Wc) of the exponential Adams predictor/corrector of the given order.

    W_j = ∫_0^h e^{λ(h−s)} ℓ_j(s) ds with ℓ_j the Lagrange polynomials through the input nodes:
    predictor nodes s = 0, −h, …, −(q−1)h (extrapolation), corrector nodes s = h, 0, …, −(q−2)h.
    Integrated by 24-point Gauss-Legendre (|λh| ≤ π here, far inside its exactness range).
    """
    xg, wg = np.polynomial.legendre.leggauss(24)
    sq = 0.5 * h * (xg + 1.0)
    wq = 0.5 * h * wg
    kern = np.exp(np.multiply.outer(lam, h - sq)) * wq          # (nm, nq)

    def lagrange(nodes):
        out = np.ones((len(nodes), len(sq)))
        for j, sj in enumerate(nodes):
            for m, sm in enumerate(nodes):
                if m != j:
                    out[j] *= (sq - sm) / (sj - sm)
        return out

    pred = [-j * h for j in range(order)]
    corr = [h] + [-j * h for j in range(order - 1)]
    Wp = kern @ lagrange(pred).T
    Wc = kern @ lagrange(corr).T
    return np.ascontiguousarray(Wp), np.ascontiguousarray(Wc)


def subnode_weights(lam, h, subnodes, degree=2):
    """Weights (subnodes + 1, nm) W_i = ∫_0^h e^{λ(h−s)} φ_i(s) ds of the sub-node values of an input.

    The input is represented over the step [0, h] by the piecewise polynomial of ``degree`` through its values
    at s_i = i·h/subnodes (panels of ``degree`` sub-intervals; subnodes must be a multiple of degree): a
    composite Newton-Cotes rule with the exponential kernel. 12-point Gauss-Legendre per panel (|λh| ≤ π).
    """
    if subnodes % degree:
        raise ValueError(f'mesh_subnodes: {subnodes} must be a multiple of the panel degree {degree}')
    xg, wg = np.polynomial.legendre.leggauss(12)
    W = np.zeros((subnodes + 1, len(lam)), complex)
    dh = h / subnodes
    for p0 in range(0, subnodes, degree):
        a, b = p0 * dh, (p0 + degree) * dh
        s = a + 0.5 * (b - a) * (xg + 1.0)
        kern = np.exp(np.multiply.outer(lam, h - s)) * (0.5 * (b - a) * wg)     # (nm, ng)
        nodes = a + dh * np.arange(degree + 1)
        for j in range(degree + 1):
            ell = np.ones_like(s)
            for m in range(degree + 1):
                if m != j:
                    ell *= (s - nodes[m]) / (nodes[j] - nodes[m])
            W[p0 + j] += kern @ ell
    return W


def pack_kernel(lam, h, order, L, Cy, Dy, Ca, Da, precision, mesh_channel=None, mesh_subnodes=0, Cv=None):
    """The ``kernel`` tuple of a basis for advance_block.

    lam (nm,) kept eigenvalues (rad/s); h internal step (s); order: of the exponential Adams method; L (nm, nc) modal input projection; Cy (ny, nm), Dy (ny, nc) the state
    channels' output projection and static correction; Ca (no, nm), Da (no, nc) the accelerations'. precision:
    'float32' or 'float64' for the modal part. mesh_subnodes > 0: the mesh channel ``mesh_channel`` enters
    through sub-node weights (see advance_block's mesh split) and its column of L is zeroed. Cv (nv, nm): the
    creep channels' velocity projection (advance_block's creep channels; None: none).
    """
    Wp, Wc = exponential_adams_weights(lam, h, order)
    low = min(2, order)
    Wp2, Wc2 = (np.zeros_like(Wp), np.zeros_like(Wc))          # order 2, padded with zeros to ``order`` rows
    Wp2[:, :low], Wc2[:, :low] = exponential_adams_weights(lam, h, low)
    modal = np.dtype(precision)

    def c(a):                          # the modal part's arrays, in its precision
        return np.ascontiguousarray(a, dtype=modal)
    f64 = np.ascontiguousarray
    E = np.exp(lam * h)
    Lin = np.array(L)
    if mesh_subnodes:
        Wm = subnode_weights(lam, h, mesh_subnodes) * Lin[:, mesh_channel]
        Lin[:, mesh_channel] = 0.0
    else:
        Wm = np.zeros((1, len(lam)), complex)
    Cv = np.zeros((0, len(lam)), complex) if Cv is None else Cv
    return (c(E.real), c(E.imag), c(Wp.T.real), c(Wp.T.imag), c(Wc.T.real), c(Wc.T.imag),
            c(Wp2.T.real), c(Wp2.T.imag), c(Wc2.T.real), c(Wc2.T.imag), c(Lin.T.real), c(Lin.T.imag),
            c(Cy.real), c(Cy.imag), f64(Dy), c(Ca.real), c(Ca.imag), f64(Da), c(Wm.real), c(Wm.imag), c(Cv.real), c(Cv.imag))
