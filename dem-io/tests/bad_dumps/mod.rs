//! Dumps the per-atom reader (or its state check) must refuse, with the words the
//! error must hold; shared by `dump_validation.rs` and the fuzz test.

/// The frame head: step 5, two grains, the shear cell's flags; the atom lines follow on
/// line 10 and 11.
pub const HEAD: &str =
    "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 10\n0 10\n0 20\n";

/// `(what the dump holds, the atom lines after HEAD, words the error must hold)`;
/// refused by the reader itself.
pub const REFUSED_BY_READER: &[(&str, &str, &[&str])] = &[
    (
        "NaN velocity",
        "ITEM: ATOMS id type radius mass x y z vx vy vz\n1 1 0.5 1 1 1 1 0 0 0\n2 1 0.5 1 2 2 2 0 nan 0\n",
        &["line 11:", "grain id 2", "column `vy`", "not finite"],
    ),
    (
        "infinite position",
        "ITEM: ATOMS id type radius mass x y z\n7 1 0.5 1 inf 1 1\n8 1 0.5 1 2 2 2\n",
        &["line 10:", "grain id 7", "column `x`", "not finite"],
    ),
    (
        "negative infinite mass",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 1 0.5 -inf 2 2 2\n",
        &["line 11:", "grain id 2", "column `mass`", "not finite"],
    ),
    (
        "NaN diameter",
        "ITEM: ATOMS id diameter x y z\n1 NaN 1 1 1\n2 1 2 2 2\n",
        &["line 10:", "grain id 1", "column `diameter`", "not finite"],
    ),
    (
        "infinite force",
        "ITEM: ATOMS id x y z fx fy fz\n1 1 1 1 0 0 0\n2 2 2 2 0 0 infinity\n",
        &["line 11:", "grain id 2", "column `fz`", "not finite"],
    ),
    (
        "duplicate id",
        "ITEM: ATOMS id type radius mass x y z\n4 1 0.5 1 1 1 1\n4 2 0.5 1 2 2 2\n",
        &["line 11:", "grain id 4 appears twice", "first on line 10"],
    ),
    (
        "type 0",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 0 0.5 1 2 2 2\n",
        &[
            "line 11:",
            "grain id 2",
            "column `type`",
            "type 0 is not allowed",
        ],
    ),
    (
        "negative type",
        "ITEM: ATOMS id type radius mass x y z\n1 -3 0.5 1 1 1 1\n2 1 0.5 1 2 2 2\n",
        &[
            "line 10:",
            "grain id 1",
            "column `type`",
            "`-3` is not a grain type",
        ],
    ),
    (
        "non-numeric value",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 1 0.5 1 2 abc 2\n",
        &["line 11:", "grain id 2", "column `y`", "cannot read `abc`"],
    ),
    (
        "no id column",
        "ITEM: ATOMS type radius mass x y z\n1 0.5 1 1 1 1\n1 0.5 1 2 2 2\n",
        &["line 9:", "has no `id` column"],
    ),
    (
        "no positions",
        "ITEM: ATOMS id type radius mass\n1 1 0.5 1\n2 1 0.5 1\n",
        &["line 9:", "has no `x` column", "needs positions"],
    ),
    (
        "two of three velocity columns",
        "ITEM: ATOMS id x y z vx vy\n1 1 1 1 0 0\n2 2 2 2 0 0\n",
        &["line 9:", "has no `vz` column", "all three or none"],
    ),
];

/// Read without error, refused when made a checked state (types 1..=7).
pub const REFUSED_AS_STATE: &[(&str, &str, &[&str])] = &[
    (
        "no type column",
        "ITEM: ATOMS id radius mass x y z\n1 0.5 1 1 1 1\n2 0.5 1 2 2 2\n",
        &["line 9:", "has no `type` column"],
    ),
    (
        "no radius column",
        "ITEM: ATOMS id type mass x y z\n1 1 1 1 1 1\n2 1 1 2 2 2\n",
        &["line 9:", "has no `radius` column", "`diameter`"],
    ),
    (
        "no mass column",
        "ITEM: ATOMS id type radius x y z\n1 1 0.5 1 1 1\n2 1 0.5 2 2 2\n",
        &["line 9:", "has no `mass` column"],
    ),
    (
        "type above the allowed range",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 8 0.5 1 2 2 2\n",
        &[
            "line 11:",
            "grain id 2",
            "column `type`",
            "outside the allowed types 1..=7",
        ],
    ),
    (
        "zero radius",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0 1 1 1 1\n2 1 0.5 1 2 2 2\n",
        &[
            "line 10:",
            "grain id 1",
            "column `radius`",
            "must be finite and > 0",
        ],
    ),
    (
        "negative diameter",
        "ITEM: ATOMS id type diameter mass x y z\n1 1 1 1 1 1 1\n2 1 -1 1 2 2 2\n",
        &[
            "line 11:",
            "grain id 2",
            "column `diameter`: -1 is not allowed",
            "must be finite and > 0",
        ],
    ),
    (
        "zero mass",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 1 0.5 0 2 2 2\n",
        &[
            "line 11:",
            "grain id 2",
            "column `mass`",
            "must be finite and > 0",
        ],
    ),
];

/// The type count the state checks use.
pub const TYPE_COUNT: u32 = 7;
