#!/usr/bin/env python3
"""Writes example_class_c.csv: a 340 m road profile of ISO 8608 class C, 5 cm apart.

How it was made (run `python3 scenarios/roads/make_example.py` to make the same bytes again):
random-phase harmonics at n_k = k / L (L = 1000 m) for every n_k in 0.011-2.83 cycles/m, each of
amplitude sqrt(2 Phi(Omega_k) dOmega), Phi(Omega) = 16e-6 Omega^-2 m^3 (class C, per rad/m),
dOmega = 2 pi / L, phases uniform from Python's Mersenne Twister seeded with 8608 (the same
method as the bench's generated ISO road, docs/model.md section 3, by direct summation here).
Heights are rounded to 0.1 mm, as a profilometer would give them. Standard library only.
"""
import math
import os
import random

L = 1000.0
LENGTH = 340.0
DX = 0.05
PHI0 = 16e-6  # class C, m^3 per rad/m at Omega0 = 1 rad/m


def main():
    rng = random.Random(8608)
    d_omega = 2 * math.pi / L
    harmonics = []
    for k in range(math.ceil(0.011 * L), math.floor(2.83 * L) + 1):
        omega = k * d_omega
        amp = math.sqrt(2 * PHI0 * omega ** -2 * d_omega)
        harmonics.append((omega, amp, 2 * math.pi * rng.random()))
    points = round(LENGTH / DX) + 1
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "example_class_c.csv")
    with open(out, "w", newline="\n") as f:
        f.write("# ISO 8608 class C, 340 m, 5 cm apart: made by scenarios/roads/make_example.py\n")
        f.write("distance_m,height_m\n")
        for j in range(points):
            x = j * DX
            z = sum(a * math.cos(w * x + p) for w, a, p in harmonics)
            f.write(f"{x:.2f},{z:.4f}\n")


if __name__ == "__main__":
    main()
