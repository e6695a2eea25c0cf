"""The disputed closed loops' table (``finite_empc.paper.verdicts``): one row per dispute, the certificate's verdict."""

from types import SimpleNamespace

from finite_empc.paper.certified import CertifiedLoop, CertifiedStudy, loop_verdict
from finite_empc.paper.verdicts import disputed_section


def _loop(jtr, undetermined=(), tree=None, certified=True, margin=2e-5, determined=None):
    tree = tree or (jtr, jtr, 0, True, (jtr,))
    return CertifiedLoop(jtr, 1e-5, 5e-10, undetermined, certified, 10, 8, 1.0, tree, margin, 0,
                         determined_margin=margin if determined is None and not undetermined else determined)


def _studies():
    paper = {"linear": {2: 5.52, 3: 5.6305, 4: 5.63, 5: 2.0, 6: 1.5, 7: 1.7, 8: 1.9},
             "undiscounted": {19: 1.8652, 20: 2.93}}
    certified = {
        ("linear", 2): _loop(5.6305),                                   # local right, paper wrong
        ("linear", 3): _loop(5.6305),                                   # no dispute: both agree
        ("linear", 4): _loop(3.54, (5,), (3.538, 3.544, 12, True, (3.538, 3.541, 3.544)), margin=-1e-3,
                             determined=3.2e-6),                        # tie tree, local inside
        ("linear", 7): _loop(1.7, (9,), (1.7, 1.8, 4, False, (1.7, 1.8))),  # incomplete tie tree: undetermined
        ("linear", 5): _loop(2.0004),                                   # both within the paper's precision
        ("linear", 6): _loop(1.2),                                      # neither
        ("linear", 8): _loop(1.9, certified=False),                     # a step not certified
        ("undiscounted", 19): _loop(1.865173),                          # the paper right, local wrong
    }
    local = {("linear", 2): 5.6305, ("linear", 3): 5.6305, ("linear", 4): 3.541, ("linear", 5): 2.0002,
             ("linear", 6): 1.3, ("linear", 7): 1.9, ("linear", 8): 2.5, ("undiscounted", 19): 2.657966,
             ("undiscounted", 20): 2.464}
    results = {k: (v, paper[k[0]].get(k[1]), None, None) for k, v in local.items()}
    grid = SimpleNamespace(refined=SimpleNamespace(results=results, schemes=("linear", "pstep", "undiscounted")),
                           transient={k: v + 0.1 for k, v in local.items()})
    study = CertifiedStudy(l_star=-0.2, l_star_bound=-0.2, elapsed=1.0, ss_checks={}, results=certified,
                           paper_tp=paper, paper_aap={})
    return grid, study


def test_each_dispute_ends_with_what_the_certificate_confirms():
    grid, study = _studies()
    (diff,), text = disputed_section(grid, study)
    rows = {tuple(r.split(" | ")[:2]): r for r in text.splitlines() if r.startswith("| linear") or
            r.startswith("| undiscounted")}
    rows = {(name.strip("| "), int(N)): r for (name, N), r in rows.items()}
    assert ("linear", 3) not in rows  # local and certified agree with the paper: no dispute
    assert rows[("linear", 2)].endswith("| the local loop: the paper's loop is not the MPC's |")
    assert ("[3.538000, 3.544000] (3 J^tr) (gap 5.0e-10, near-ties at 1 step, elsewhere margin >= 3.2e-06)"
            in rows[("linear", 4)])
    assert "(gap 5.0e-10, near-ties at 1 step)" in rows[("linear", 7)]  # no other step: no margin
    assert "the local loop" in rows[("linear", 4)]
    assert rows[("linear", 5)].endswith("| the paper and the local loop |")
    assert rows[("linear", 6)].endswith("| neither: the paper's and the local loop are not the MPC's |")
    assert "undetermined at step 9" in rows[("linear", 7)]
    assert "not every step certified" in rows[("linear", 8)]
    assert rows[("undiscounted", 19)].endswith("| the paper: the local loop took a non-global step |")
    assert "| 1.865173 (gap 5.0e-10, margin 2.0e-05) |" in rows[("undiscounted", 19)]
    assert "| 2.564000 | 2.464000 | - | 2.930000 | no certificate" in rows[("undiscounted", 20)]
    assert ("the certificate confirms the paper at undiscounted N = 19; the local loop at linear N = 2, 4; both "
            "the paper and the local loop at linear N = 5; neither at linear N = 6;") in diff
    assert "nothing (no certificate) at undiscounted N = 20." in diff


def test_no_dispute_no_section():
    grid, study = _studies()
    grid.refined.results = {}
    study = CertifiedStudy(**{**study.__dict__, "results": {("linear", 3): _loop(5.6305)}})
    assert disputed_section(grid, study) == ([], "")


def test_loop_verdict_reads_the_tie_tree_only_when_complete():
    tree = (1.0, 2.0, 3, True, (1.0, 2.0))
    assert loop_verdict(_loop(1.0, (4,), tree), 2.0)[0] == "confirms"
    assert loop_verdict(_loop(1.0, (4,), tree), 3.0)[0] == "differs"
    assert loop_verdict(_loop(1.0, (4,), tree[:3] + (False, tree[4])), 2.0)[0] == "undetermined"
    assert loop_verdict(_loop(1.0), None)[0] == "no paper value"
    assert loop_verdict(_loop(1.0), 1.0004)[0] == "confirms" and loop_verdict(_loop(1.0), 1.0006)[0] == "differs"
