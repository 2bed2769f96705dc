import itertools, numpy as np, sys
sys.path.insert(0, '/work/wt-energy')
from tests.loop.test_switch_energy import _state, _energy, SETTINGS, KNOWLEDGE, FILES
from cmr_kb.kb import load_knowledge
from cmr_kb.loop.simulation import build_plant_form, carry_over, carried_fields
for f in FILES:
    kb = load_knowledge(KNOWLEDGE / f)
    forms = {n: build_plant_form(kb, n, {}, **SETTINGS) for n in kb.frames if n != kb.root}
    for drift in (False, True):
        rng = np.random.default_rng(22); rows = []
        for a, b in itertools.permutations(forms, 2):
            old, new = forms[a], forms[b]
            if old.M.shape != new.M.shape or (drift and not old.plant.solution.rigid_body_modes): continue
            z = _state(old, rng, drift); n = old.n_modes
            u, v = old.Phi @ z[:n], old.Phi @ z[n:]
            before = _energy(old, u, v)
            ua, va = carried_fields(old, new, u, v)
            zn, acc = carry_over(old, z, new); m = new.n_modes
            after = _energy(new, new.Phi @ zn[:m], new.Phi @ zn[m:])
            rows.append((after / before, _energy(new, ua, va) / before, acc.scaled_by, a, b))
        rows.sort(reverse=True)
        print(f, "drift" if drift else "elastic", len(rows), "worst kept", rows[0][0], rows[0][3:], "worst all-DOF", max(r[1] for r in rows), "min scaled_by", min(r[2] for r in rows))
