#!/usr/bin/env python3
"""Opens one of dem's contact dumps (`dump local` form, dem-io/src/contact_dump.rs) with
OVITO's "LAMMPS dump local" reader and prints what OVITO sees.

OVITO reads a dump local file as per-bond data, with the `id1 id2` columns mapped to
the bond property `Particle Identifiers` (components 1 and 2). Two ways:
1. `import_file` of the contact dump alone: a data collection with no particles and
   one bond per entry (every row, walls included), properties by column name;
2. bonds of the grains: a particle file of the same state (default:
   bench/lammps/shear_ref.data) with a Load trajectory modifier reading the contact
   dump, which turns the ids into bond topology.

A wall contact's row has id2 = 0, which names no particle: OVITO refuses the whole
frame ("Particle id 0 referenced by bond #k does not exist"). The script shows that
error, then loads a copy of the file with the pair rows only (wall == 0).

    pip install ovito        # 3.17.2 here; headless, no display needed
    python3 ovito_check.py CONTACT_DUMP [PARTICLE_FILE]

Not part of the Rust tests or CI.
"""
import os
import sys
import tempfile

from ovito.io import import_file
from ovito.modifiers import LoadTrajectoryModifier

# dem's columns (CONTACT_COLUMNS in contact_dump.rs); id1 id2 carry the grain ids
COLUMNS = ["Particle Identifiers.1", "Particle Identifiers.2", "wall",
           "bx", "by", "bz", "nx", "ny", "nz",
           "fnx", "fny", "fnz", "ftx", "fty", "ftz", "overlap", "sliding"]


def load(particles, contacts):
    pipeline = import_file(particles, atom_style="sphere")
    modifier = LoadTrajectoryModifier()
    modifier.source.load(contacts, columns=COLUMNS)
    pipeline.modifiers.append(modifier)
    return pipeline.compute()


def pairs_only(path):
    """A copy of a one-frame contact dump without its wall rows (column `wall` != 0)."""
    lines = open(path).read().splitlines()
    head = lines.index(next(l for l in lines if l.startswith("ITEM: ENTRIES")))
    wall = lines[head].split()[2:].index("wall")
    rows = [l for l in lines[head + 1:] if l.split()[wall] == "0"]
    count = lines.index("ITEM: NUMBER OF ENTRIES") + 1
    lines[count] = str(len(rows))
    out = tempfile.NamedTemporaryFile("w", suffix=".dump", delete=False)
    out.write("\n".join(lines[:head + 1] + rows) + "\n")
    out.close()
    return out.name


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    contacts = sys.argv[1]
    particles = sys.argv[2] if len(sys.argv) > 2 else os.path.join(here, "../../shear_ref.data")
    alone = import_file(contacts, columns=COLUMNS).compute().particles.bonds
    walls = int((alone["wall"] != 0).sum())
    print(f"alone: {alone.count} entries ({alone.count - walls} pairs, {walls} wall contacts); "
          f"last: ids {[int(i) for i in alone['Particle Identifiers'][-1]]}, wall "
          f"{int(alone['wall'][-1])}, fnz {float(alone['fnz'][-1])!r}")
    try:
        data = load(particles, contacts)
    except RuntimeError as e:
        print(f"OVITO on the whole file: {e}")
        contacts = pairs_only(contacts)
        print("OVITO on the pair rows only:")
        data = load(particles, contacts)
    bonds = data.particles.bonds
    print(f"particles: {data.particles.count}")
    print(f"bonds (contacts): {bonds.count}")
    print(f"bond properties: {list(bonds.keys())}")
    topo = bonds["Topology"]
    ids = data.particles["Particle Identifier"]
    wall = bonds["wall"]
    print(f"pairs: {int((wall == 0).sum())}, wall contacts: {int((wall != 0).sum())}")
    def vec(prefix, k):
        return " ".join(repr(float(bonds[prefix + c][k])) for c in "xyz")

    for k in range(3):
        a, b = topo[k]
        print(f"bond {k}: ids {ids[a]} {ids[b]}, b = {vec('b', k)}, Fn = {vec('fn', k)}, "
              f"Ft = {vec('ft', k)}, overlap {float(bonds['overlap'][k])!r}")
    print(f"attributes: Timestep {data.attributes.get('Timestep')}")


if __name__ == "__main__":
    main()
