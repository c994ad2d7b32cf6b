"""The paper's hollow axle as a lone free-free shaft, shared by the FE tests: its constants, its
minimal machine file, and its stiffness and mass assembled straight from timoshenko_element (an
assembly independent of loco_vib.model.assembly)."""
import numpy as np

from loco_vib.model.shaft import timoshenko_element

E, GS, RHO = 2.1e11, 8.1e10, 7850.0
L, DO, DI = 2.1, 0.200, 0.065          # the paper's hollow axle

MINIMAL_YAML = '''\
materials:
  steel: {youngs_modulus: 2.1e11, shear_modulus: 8.1e10, density: 7850}
shafts:
  - name: axle
    material: steel
    segments:
      - {length: 2.1, outer_diameter: 0.200, inner_diameter: 0.065, elements: 20}
'''


def assemble_shaft(elements, length=L, do=DO, di=DI):
    """(M, K) of a uniform free-free shaft of ``elements`` equal Timoshenko elements, 6 DOF per node."""
    Me, Ke, _ = timoshenko_element(length / elements, do, di, E, GS, RHO)
    n = 6 * (elements + 1)
    M, K = np.zeros((n, n)), np.zeros((n, n))
    for e in range(elements):
        idx = np.arange(6 * e, 6 * e + 12)
        M[np.ix_(idx, idx)] += Me
        K[np.ix_(idx, idx)] += Ke
    return M, K
