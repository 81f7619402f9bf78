"""How often the simulated cameras' dough surface has a hole in a thin sheet: the share of columns through a slab of
randomly placed particles (one per unit volume, the MPM's particle density after heavy deformation) where the
particles' smoothed density never reaches the surface's threshold. The surface is `robocook_sim::surface`'s: the
kernel (1 - r^2/R^2)^3 with R = 2 particle spacings, the iso-surface at half of what a full cubic lattice gives.

    .venv/bin/python bench/thin_sheet_surface.py

prints, per slab thickness in particle spacings, the share of 25 x 25 probed columns with no surface (seed 0):
1.5: 0.195, 2: 0.083, 2.5: 0.019, 3: 0.013, 3.5: 0, 4: 0 (docs/dough.md, the dumpling on the plane-held cell).
"""
import numpy as np

R = 2.0


def kernel(r2):
    t = 1 - r2 / (R * R)
    return np.where(t > 0, t**3, 0)


def main():
    rng = np.random.default_rng(0)
    g = np.arange(-2, 3)
    i, j, k = np.meshgrid(g, g, g, indexing="ij")
    half = 0.5 * kernel((i**2 + j**2 + k**2).astype(float)).sum()
    side = 24
    for thickness in (1.5, 2, 2.5, 3, 3.5, 4):
        points = rng.random((int(thickness * side * side), 3)) * [side, side, thickness]
        holes = total = 0
        for x in np.linspace(6, 18, 25):
            for y in np.linspace(6, 18, 25):
                density = [kernel(((points - [x, y, z]) ** 2).sum(1)).sum() for z in np.linspace(0, thickness, 10)]
                total += 1
                holes += max(density) < half
        print(f"{thickness}: {holes / total:.3f}")


if __name__ == "__main__":
    main()
