"""Draws docs/architecture.png: the core's packages in the order they depend on each other, from the imports.

    ./dev python docs/make_architecture.py

Each package of photon_engine/core is a box with its modules; an arrow runs from a package to every package
its modules import (read from the sources with ast, so the picture is the code's, not a drawing of it).
"""

import ast
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORE = os.path.join(ROOT, "photon_engine", "core")
ORDER = ["kernels", "scene", "rays", "surfaces", "media", "lights", "maps", "photons", "rendering"]


def packages():
    """{package: [module, ...]} and {(package, imported package)} from the core's relative imports."""
    modules, edges = {}, set()
    for package in ORDER:
        folder = os.path.join(CORE, package)
        names = sorted(f[:-3] for f in os.listdir(folder) if f.endswith(".py") and f != "__init__.py")
        modules[package] = names
        for name in names:
            tree = ast.parse(open(os.path.join(folder, name + ".py")).read())
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and node.level == 2 and node.module:
                    target = node.module.split(".")[0]
                    if target in ORDER and target != package:
                        edges.add((package, target))
    return modules, edges


def main(path=os.path.join(ROOT, "docs", "architecture.png")):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    modules, edges = packages()
    width, gap = 2.3, 0.45
    x = {p: i * (width + gap) for i, p in enumerate(ORDER)}
    height = 0.34 * max(len(m) for m in modules.values()) + 0.9
    fig, ax = plt.subplots(figsize=(len(ORDER) * 2.05, 5.2))
    for package, names in modules.items():
        ax.add_patch(FancyBboxPatch((x[package], 0), width, height, boxstyle="round,pad=0.04", fc="#eef3fb",
                                    ec="#3a5a8c", lw=1.2))
        ax.text(x[package] + width / 2, height - 0.35, f"{package}/", ha="center", va="center", fontsize=11,
                weight="bold", family="monospace")
        for i, name in enumerate(names):
            ax.text(x[package] + 0.15, height - 0.85 - 0.34 * i, f"{name}.py", fontsize=8.5, family="monospace",
                    va="center")
    for number, (source, target) in enumerate(sorted(edges, key=lambda e: (ORDER.index(e[0]), ORDER.index(e[1])))):
        ax.add_patch(FancyArrowPatch((x[source] + width * 0.3, height + 0.05), (x[target] + width * 0.7, height + 0.05),
                                     connectionstyle=f"arc3,rad={0.3 + 0.03 * (number % 4)}", arrowstyle="-|>",
                                     mutation_scale=10, lw=0.8, color="#7a7a7a"))
    ax.set_xlim(-0.3, x[ORDER[-1]] + width + 0.3)
    ax.set_ylim(-0.3, height + 4.2)
    ax.axis("off")
    ax.set_title("photon_engine/core: each package imports only those to its left (arrows: imports)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}: {len(edges)} imports between packages, none to the right")
    return edges


if __name__ == "__main__":
    edges = main(*sys.argv[1:])
    upward = [(s, t) for s, t in edges if ORDER.index(t) > ORDER.index(s)]
    sys.exit(1 if upward else 0)
