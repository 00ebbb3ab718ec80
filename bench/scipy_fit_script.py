"""The peer of `brdffit fit FILE --model blinn` end to end: a plain scipy script (NumPy model, least_squares
from one generic start) on the same CSV, as a user would write it. Run: python bench/scipy_fit_script.py FILE"""

import json
import sys

import numpy as np
from numpy_reference import blinn_brdf, cosines
from scipy.optimize import least_squares


def main(path: str) -> None:
    with open(path) as f:
        lines = [line for line in f if line.strip() and not line.startswith("#")]
    table = np.genfromtxt(lines, delimiter=",", names=True)
    cos = cosines(table["theta_i"], table["phi_i"], table["theta_o"], table["phi_o"])
    sigma = table["sigma"] if "sigma" in table.dtype.names else np.ones(len(table))
    y = table["brdf"]
    fit = least_squares(lambda p: (blinn_brdf(p, cos) - y) / sigma, x0=[0.5, 1.0, 0.3, 1.5],
                        bounds=([0, 0, 1e-6, 1], [1, np.inf, 1, np.inf]), method="trf", xtol=1e-12, ftol=1e-12)
    print(json.dumps(dict(zip(("kd", "ks", "c3", "n"), fit.x.tolist()))))


if __name__ == "__main__":
    main(sys.argv[1])
