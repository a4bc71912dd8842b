#!/usr/bin/env python3
"""Golden numbers for the exact GP (core/src/field/gp.rs) from scikit-learn.

Run once, by hand, when the test cases change (needs scikit-learn; the tests do not):

    python3 -m venv /tmp/skl && /tmp/skl/bin/pip install scikit-learn
    /tmp/skl/bin/python scripts/gp_golden.py > fixtures/gp/sklearn-golden.json

The data set is defined by the formula in `dataset()`; core/src/field/tests.rs builds the same
points and checks them against the copy stored in the JSON before using the golden numbers.
scikit-learn's GaussianProcessRegressor has a zero mean, so the constant mean is fixed at the
sample mean: y - mean(y) is what it is fitted on.
"""
import json
import math
import sys

import numpy as np
import sklearn
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel


def dataset(n):
    xs, ys = [], []
    for i in range(n):
        x = ((i * 37) % 101) / 101.0 * 20.0
        y = ((i * 61) % 103) / 103.0 * 15.0
        noise = (((i * 7919) % 1000) / 1000.0 - 0.5) * 3.0
        xs.append([x, y])
        ys.append(-60.0 + 8.0 * math.sin(x / 4.0) + 5.0 * math.cos(y / 3.0) + noise)
    return xs, ys


def case(name, n, fixed, queries):
    xs, ys = dataset(n)
    X, Y = np.array(xs), np.array(ys)
    mean = float(Y.mean())
    sf2, ell, sn2 = fixed
    kernel = ConstantKernel(sf2) * RBF(ell) + WhiteKernel(sn2)
    gp = GaussianProcessRegressor(kernel=kernel, optimizer=None, alpha=0.0).fit(X, Y - mean)
    lml, grad = gp.log_marginal_likelihood(gp.kernel_.theta, eval_gradient=True)
    Q = np.array(queries)
    mu, std = gp.predict(Q, return_std=True)
    opt = GaussianProcessRegressor(kernel=kernel, alpha=0.0, n_restarts_optimizer=8, random_state=0).fit(X, Y - mean)
    theta = np.exp(opt.kernel_.theta)
    omu, ostd = opt.predict(Q, return_std=True)
    return {
        "name": name,
        "n": n,
        "x": xs,
        "y": ys,
        "mean": mean,
        "fixed": {"signal_var": sf2, "length_scale_m": ell, "noise_var": sn2},
        "fixed_lml": float(lml),
        # d LML / d (log signal_var, log length_scale, log noise_var)
        "fixed_lml_grad_log": [float(g) for g in grad],
        "queries": queries,
        "fixed_pred_mean": [float(m + mean) for m in mu],
        # std of a new observation: latent variance + noise variance
        "fixed_pred_std": [float(s) for s in std],
        "opt": {"signal_var": float(theta[0]), "length_scale_m": float(theta[1]), "noise_var": float(theta[2])},
        "opt_lml": float(opt.log_marginal_likelihood_value_),
        "opt_pred_mean": [float(m + mean) for m in omu],
        "opt_pred_std": [float(s) for s in ostd],
    }


queries = [[0.5, 0.5], [3.0, 7.0], [10.0, 7.5], [19.5, 14.5], [12.0, 2.0], [25.0, 20.0], [7.7, 11.1], [15.0, 9.0]]
out = {
    "generator": "scripts/gp_golden.py",
    "sklearn": sklearn.__version__,
    "kernel": "ConstantKernel*RBF + WhiteKernel, alpha=0, zero mean on y - mean(y)",
    "cases": [
        case("small", 30, (30.0, 4.0, 2.0), queries),
        case("medium", 80, (10.0, 2.0, 0.5), queries),
    ],
}
json.dump(out, sys.stdout, indent=1)
sys.stdout.write("\n")
