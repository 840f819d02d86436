"""The estimator's bank as a numba kernel: the Python reference for the speed table.

The same work as `examples/estimator_only`'s bank on the same flight, written the
direct way: every cell of each channel's bank (13 x 17 grid + the nominal cell) is a
Kalman filter with its own full 4x4 covariance, predicted and updated (Joseph form) at
every aid sample, its innovation gated on the selected cell, both log-likelihoods
accumulated, and the mixture state and covariance of each channel formed at every
update. No frozen gains and no covariance shared between the channels (the two tricks
ins-health uses). Inputs come from `examples/bank_inputs` (model, discretisations,
observations); the final mixture states are checked against the estimator's.

    python numba_bank.py PREFIX   ->  prints "numba bank: N updates in S s" and the check
"""

import json
import math
import sys
import time

import numpy as np
from numba import njit


@njit(cache=False, fastmath=False)
def run_bank(obs, steps_phi, steps_qa, steps_qg, steps_lambda, cell_row, cell_ss, p0,
             gate, log_floor, n_updates):
    n_cells = cell_row.shape[0]
    n_ch = 2
    x = np.zeros((n_ch, n_cells, 4))
    p = np.zeros((n_ch, n_cells, 4, 4))
    for c in range(n_ch):
        for i in range(n_cells):
            p[c, i] = p0[i]
    lc = np.zeros((n_ch, n_cells))
    lf = np.zeros((n_ch, n_cells))
    best = np.full(n_ch, n_cells - 1)
    mix_x = np.zeros((n_ch, 4))
    mix_p = np.zeros((n_ch, 4, 4))
    xp = np.zeros(4)
    pp = np.zeros((4, 4))
    m = np.zeros((4, 4))
    w = np.zeros(n_cells)
    ln2pi = math.log(2.0 * math.pi)
    for k in range(n_updates):
        s_idx = int(obs[k, 0])
        lam = steps_lambda[s_idx]
        for c in range(n_ch):
            z = obs[k, 1 + c]
            r = obs[k, 3 + c]
            # Gate on the selected cell.
            i = best[c]
            phi = steps_phi[s_idx, cell_row[i]]
            x0 = 0.0
            for b in range(4):
                x0 += phi[0, b] * x[c, i, b]
            s_sel = r
            for a in range(4):
                for b in range(4):
                    acc = 0.0
                    for e in range(4):
                        acc += phi[a, e] * p[c, i, e, b]
                    m[a, b] = acc
            acc = 0.0
            for e in range(4):
                acc += m[0, e] * phi[0, e]
            s_sel += acc + steps_qa[s_idx, cell_row[i], 0, 0] \
                + steps_qg[s_idx, cell_row[i], 0, 0] * cell_ss[i]
            gated = abs(z - x0) / math.sqrt(s_sel) > gate
            best_v = -np.inf
            best_i = 0
            for i in range(n_cells):
                row = cell_row[i]
                phi = steps_phi[s_idx, row]
                # M1: x- = Phi x; M2: P- = Phi P Phi^T + Qd.
                for a in range(4):
                    acc = 0.0
                    for b in range(4):
                        acc += phi[a, b] * x[c, i, b]
                    xp[a] = acc
                for a in range(4):
                    for b in range(4):
                        acc = 0.0
                        for e in range(4):
                            acc += phi[a, e] * p[c, i, e, b]
                        m[a, b] = acc
                for a in range(4):
                    for b in range(4):
                        acc = 0.0
                        for e in range(4):
                            acc += m[a, e] * phi[b, e]
                        pp[a, b] = acc + steps_qa[s_idx, row, a, b] \
                            + steps_qg[s_idx, row, a, b] * cell_ss[i]
                if gated:
                    for a in range(4):
                        x[c, i, a] = xp[a]
                        for b in range(4):
                            p[c, i, a, b] = pp[a, b]
                    lf[c, i] *= lam
                    continue
                # M3: S, K; M4: x+ and the Joseph form.
                s = pp[0, 0] + r
                nu = z - xp[0]
                for a in range(4):
                    x[c, i, a] = xp[a] + pp[a, 0] / s * nu
                for a in range(4):
                    for b in range(4):
                        ka = pp[a, 0] / s
                        kb = pp[b, 0] / s
                        p[c, i, a, b] = pp[a, b] - ka * pp[0, b] - pp[a, 0] * kb + s * ka * kb
                ll = -0.5 * (ln2pi + math.log(s) + nu * nu / s)
                lc[c, i] += ll
                lf[c, i] = lam * lf[c, i] + ll
                if lf[c, i] > best_v:
                    best_v = lf[c, i]
                    best_i = i
            if not gated:
                best[c] = best_i
            # The mixture, every update: weights, state, covariance.
            top = lf[c, best[c]]
            total = 0.0
            for i in range(n_cells):
                d = lf[c, i] - top
                w[i] = math.exp(d) if d >= log_floor else 0.0
                total += w[i]
            for a in range(4):
                acc = 0.0
                for i in range(n_cells):
                    acc += w[i] / total * x[c, i, a]
                mix_x[c, a] = acc
            for a in range(4):
                for b in range(4):
                    acc = 0.0
                    for i in range(n_cells):
                        if w[i] > 0.0:
                            da = x[c, i, a] - mix_x[c, a]
                            db = x[c, i, b] - mix_x[c, b]
                            acc += w[i] / total * (p[c, i, a, b] + da * db)
                    mix_p[c, a, b] = acc
    return mix_x, mix_p


def load(prefix):
    with open(prefix + ".json") as f:
        meta = json.load(f)
    obs = np.fromfile(prefix + ".f64", dtype="<f8").reshape(-1, 5)
    steps = meta["steps"]
    n_rows = len(steps[0]["rows"])
    shape = (len(steps), n_rows, 4, 4)
    phi = np.array([[r["phi"] for r in s["rows"]] for s in steps]).reshape(shape)
    qa = np.array([[r["qd_accel"] for r in s["rows"]] for s in steps]).reshape(shape)
    qg = np.array([[r["qd_gyro_unit"] for r in s["rows"]] for s in steps]).reshape(shape)
    lam = np.array([s["lambda"] for s in steps])
    cells = meta["cells"]
    row = np.array([c["row"] for c in cells], dtype=np.int64)
    ss = np.array([c["sigma_scaled"] ** 2 for c in cells])
    p0 = np.array([c["p0"] for c in cells]).reshape(-1, 4, 4)
    args = (obs, phi, qa, qg, lam, row, ss, p0, float(meta["gate"]),
            math.log(meta["weight_floor"]))
    return meta, args


def main():
    prefix = sys.argv[1]
    meta, args = load(prefix)
    obs = args[0]
    # Compile (and warm up) on a few updates; time the whole flight.
    run_bank(*args, 10)
    t = time.perf_counter()
    mix_x, _ = run_bank(*args, obs.shape[0])
    seconds = time.perf_counter() - t
    print(f"numba bank: {obs.shape[0]} updates in {seconds:.2f} s")
    # The same bank as the estimator's: its final mixture states, SI.
    scale = np.array(meta["scaling"])
    ok = True
    for c, want in enumerate(meta["final_states_si"]):
        got = mix_x[c] / scale
        want = np.array(want)
        err = np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-12))
        print(f"channel {c}: max relative difference to the estimator's state {err:.2e}")
        ok &= err < 1e-3
    if not ok:
        sys.exit("the numba bank does not reproduce the estimator's mixture state")


if __name__ == "__main__":
    main()
