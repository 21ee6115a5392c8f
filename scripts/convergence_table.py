"""Print the convergence tables of docs/model.md (markdown).

Free-hub natural frequencies of the Table 1 device (classical theory, l = 0) from the
Rayleigh-Ritz model with N = 1..12 clamped-free modes plus the hub angle, next to the exact
roots of the free-hub frequency equation (docs/model.md, ``microbeam.model.modes.free_hub_betas``), and the
locked-hub vs free-hub frequencies of the one-mode model of eq. (4).

Run from the repository root::

    python scripts/convergence_table.py
"""

from __future__ import annotations

import math

import numpy as np

from microbeam.model.assembly import HubBeamModel
from microbeam.model.modes import clamped_free_betas, free_hub_betas
from microbeam.model.params import TABLE1
from microbeam.model.spec import ModelSpec

N_MAX = 12
MODES_SHOWN = 3


def convergence_rows(device=TABLE1, n_max: int = N_MAX, modes: int = MODES_SHOWN):
    """Return (exact beta L, [(N, omega[rad/s], beta L), ...]) for the free-hub problem."""
    scale = device.clamped_frequency_scale
    exact = free_hub_betas(device.hub_inertia_ratio, modes)
    rows = []
    for n in range(1, n_max + 1):
        omega = HubBeamModel.from_device(device, ModelSpec(n, "classical")).frequencies_free_hub[:modes]
        rows.append((n, omega, np.sqrt(omega / scale)))
    return exact, rows


def convergence_table(device=TABLE1, n_max: int = N_MAX, modes: int = MODES_SHOWN) -> str:
    """Markdown table of the free-hub frequencies against N."""
    scale = device.clamped_frequency_scale
    exact, rows = convergence_rows(device, n_max, modes)
    head = ["N"]
    for i in range(1, modes + 1):
        head += [f"omega_{i} [rad/s]", f"beta_{i} L", f"rel. err. omega_{i}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for n, omega, bl in rows:
        cells = [str(n)]
        for i in range(modes):
            if i < n:
                err = omega[i] / (exact[i] ** 2 * scale) - 1.0
                cells += [f"{omega[i]:.6f}", f"{bl[i]:.10f}", f"{err:.2e}"]
            else:
                cells += ["-", "-", "-"]
        lines.append("| " + " | ".join(cells) + " |")
    cells = ["exact"]
    for i in range(modes):
        cells += [f"{exact[i] ** 2 * scale:.6f}", f"{exact[i]:.10f}", "0"]
    lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def one_mode_table(device=TABLE1) -> str:
    """Markdown table: locked vs free-hub first frequency, N = 1 model against exact values."""
    m = HubBeamModel.from_device(device, ModelSpec(1, "classical"))
    scale = device.clamped_frequency_scale
    locked_exact = clamped_free_betas(1)[0] ** 2 * scale
    free_exact = free_hub_betas(device.hub_inertia_ratio, 1)[0] ** 2 * scale
    rows = [
        ("hub locked (clamped-free beam)", m.frequencies_locked[0], locked_exact),
        ("hub free (J_h of Table 1)", m.frequencies_free_hub[0], free_exact),
    ]
    lines = [
        "| case | N = 1 model [rad/s] | N = 1 model [Hz] | exact [rad/s] | rel. err. |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, w, ex in rows:
        lines.append(f"| {name} | {w:.6f} | {w / (2 * math.pi):.6f} | {ex:.6f} | {w / ex - 1:.2e} |")
    return "\n".join(lines)


def main() -> None:
    d = TABLE1
    print(
        f"Table 1 device, classical theory (l = 0): J = J_h / (rho A L^3) = {d.hub_inertia_ratio:.10f}, "
        f"sqrt(EI / (rho A L^4)) = {d.clamped_frequency_scale:.6f} rad/s"
    )
    print()
    print(convergence_table(d))
    print()
    print(one_mode_table(d))


if __name__ == "__main__":
    main()
