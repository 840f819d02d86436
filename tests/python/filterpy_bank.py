"""FilterPy's MMAEFilterBank over the same 222 cells, for the speed table.

One bank per channel (222 `KalmanFilter`s: the 13 x 17 grid and the nominal cell,
with the discretisations and initial covariances of `examples/bank_inputs`), fed the
first SAMPLES aid updates of the flight; the time per update is extrapolated to the
whole flight (at ~20 ms an update, 8 h would take hours).

    python filterpy_bank.py PREFIX [SAMPLES]  ->  prints ms per update and the estimate
"""

import sys
import time

import numpy as np
from filterpy.kalman import KalmanFilter, MMAEFilterBank

from numba_bank import load


def main():
    prefix = sys.argv[1]
    samples = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    meta, (obs, phi, qa, qg, lam, row, ss, p0, _gate, _floor) = load(prefix)
    samples = min(samples, obs.shape[0] - 1)
    step = int(obs[1, 0])  # the usual step length (the first update has none)
    banks = []
    for c in range(2):
        filters = []
        for i in range(row.shape[0]):
            kf = KalmanFilter(dim_x=4, dim_z=1)
            kf.x = np.zeros((4, 1))
            kf.P = p0[i].copy()
            kf.F = phi[step, row[i]]
            kf.Q = qa[step, row[i]] + qg[step, row[i]] * ss[i]
            kf.H = np.array([[1.0, 0.0, 0.0, 0.0]])
            kf.R = np.array([[obs[1, 3 + c]]])
            filters.append(kf)
        banks.append(MMAEFilterBank(filters, np.full(len(filters), 1.0 / len(filters)), 4))
    t = time.perf_counter()
    for k in range(1, samples + 1):
        for c, bank in enumerate(banks):
            bank.predict()
            bank.update(np.array([[obs[k, 1 + c]]]))
    seconds = time.perf_counter() - t
    per_update = seconds / samples
    total = per_update * obs.shape[0]
    print(
        f"filterpy MMAEFilterBank: {per_update * 1e3:.1f} ms per aid update (both channels, "
        f"{samples} updates timed); {obs.shape[0]} updates would take {total:.0f} s"
    )


if __name__ == "__main__":
    main()
