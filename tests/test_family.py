"""Model families (brdffit._models._family): every member is its family with the member's switches, a member
fitted through the family's program reaches the member's own optimum, and the members share one program."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import brdffit
from brdffit._analysis._select import RENDERER_PRESETS, candidates
from brdffit._fit import _solve
from brdffit._models._family import DISTRIBUTION, FRESNEL, LOBE

DATA = "data_synthetic"
FORMS = candidates(RENDERER_PRESETS)
MODELS = [brdffit.model(f) for f in FORMS]
FAMILIES = brdffit.families(MODELS)


def _geometry(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    ti, to = rng.uniform(0, 90, n), rng.uniform(0, 90, n)
    ti[:5], to[5:10], ti[10:12], to[10:12] = 90.0, 90.0, 0.0, 0.0  # grazing and normal directions
    return brdffit.Geometry.from_degrees(ti, rng.uniform(-180, 180, n), to, rng.uniform(-180, 180, n))


def test_the_candidates_share_one_family_and_conductors_get_their_own():
    assert set(FAMILIES) == set(FORMS)
    assert {f.name for f in FAMILIES.values()} == {
        "family of lambert+blinn-phong-lobe|gaussian|phong-lobe|trowbridge-reitz|smith|v-groove|fresnel|schlick"}
    forms = ("blinn", "ggx-conductor", "trowbridge-reitz+fresnel-conductor", "phong", "lambert+phong-lobe+phong-lobe",
             "ggx")
    fams = brdffit.families([brdffit.model(f) for f in forms])
    assert fams["lambert+trowbridge-reitz+v-groove+fresnel"] is fams["lambert+phong-lobe"]
    assert fams["trowbridge-reitz+smith+fresnel-conductor"].param_names == ("kd", "ks", "c3", "n", "k")
    assert "lambert+phong-lobe+phong-lobe" not in fams  # two lobes: no family
    alone = brdffit.families([brdffit.model(f) for f in ("blinn", "ggx-conductor")])
    assert alone == {}  # neither shares: their own programs are faster


@pytest.mark.parametrize("quantity", ["brdf", "intensity"])
def test_every_member_is_its_family_with_its_switches(quantity):
    geom = _geometry()
    for form, m in zip(FORMS, MODELS):
        fam = FAMILIES[form]
        params = {k: v * 1.1 for k, v in fam.defaults.items()}
        own = np.asarray(m.evaluate(params, geom, quantity))
        shared = np.asarray(fam.evaluate({**params, **fam.switches(m)}, geom, quantity))
        # the switch's branch is compiled (lax.switch), the member evaluated op by op: a power's rounding differs by
        # an ulp of its logarithm, relative 5e-13 where a Phong lobe is 1e-64
        np.testing.assert_allclose(shared, own, rtol=2e-12, atol=0, equal_nan=True, err_msg=form)


def test_gradients_are_finite_where_values_are_for_switched_off_terms():
    geom = _geometry(400)
    fam = FAMILIES["lambert+trowbridge-reitz+v-groove+fresnel"]
    for form in ("lambert", "trowbridge-reitz", "lambert+trowbridge-reitz+v-groove", "phong-lobe"):
        switches = fam.switches(brdffit.model(form))

        def f(x, switches=switches):
            p = {"kd": 0.3, "ks": 0.5, "c2": 3.0, "shininess": 20.0, "c3": x[0], "n": x[1], **switches}
            return fam.evaluate(p, geom)

        values = np.asarray(f(jnp.array([0.3, 1.6])))
        jac = np.asarray(jax.jacfwd(f)(jnp.array([0.3, 1.6])))
        finite = np.isfinite(values)
        assert np.all(np.isfinite(jac[finite])), form
        if form in ("lambert", "phong-lobe"):  # nothing depends on the held parameters
            assert np.all(jac[finite] == 0)


def test_a_model_outside_the_family_is_refused_by_name():
    fam = brdffit.family_of([brdffit.model("torrance-sparrow")])
    with pytest.raises(brdffit.ModelError, match="trowbridge-reitz.*not a member"):
        fam.switches(brdffit.model("blinn"))
    with pytest.raises(brdffit.ModelError, match="2 lobes"):
        fam.switches(brdffit.model("lambert+gaussian+gaussian"))
    with pytest.raises(brdffit.ModelError, match="different parameters"):
        brdffit.family_of([brdffit.model("blinn"), brdffit.model("ggx-conductor")])


def test_held_parameters_follow_the_switches():
    fam = FAMILIES["lambert+trowbridge-reitz+v-groove+fresnel"]
    held = fam.held({**fam.switches(brdffit.model("lambert+trowbridge-reitz")), "kd": 0.1})
    assert float(held["c3"]) == 0.0 and float(held["n"]) == 1.0
    held = fam.held(fam.switches(brdffit.model("lambert")))
    assert float(held["c3"]) == 1.0 and float(held["n"]) == 1.0
    held = fam.held(fam.switches(brdffit.model("trowbridge-reitz+schlick")))
    assert float(held["c3"]) == 0.0 and float(held["n"]) == 0.0
    assert fam.switches(brdffit.model("trowbridge-reitz+schlick"))[FRESNEL] == 2.0
    assert fam.switches(brdffit.model("lambert"))[LOBE] == 0.0
    phong = fam.switches(brdffit.model("lambert+phong-lobe"))  # shininess, which blinn-phong shares; not c2, c3
    held = fam.held(phong)
    assert float(held["shininess"]) == 0.0 and float(held["c2"]) == 1.0 and float(held["c3"]) == 1.0
    assert phong[DISTRIBUTION] == 2.0  # blinn-phong-lobe, gaussian, phong-lobe, trowbridge-reitz


@pytest.fixture(scope="module")
def mgo():
    return brdffit.load(f"{DATA}/mgo_blinn_in-plane.csv")


# the preset, a member without the diffuse term and Fresnel (n held), another distribution, lambert alone (all held)
MEMBERS = ("blinn", "trowbridge-reitz+v-groove", "lambert+phong-lobe", "lambert")


@pytest.mark.slow
@pytest.mark.parametrize("residual, members", [(None, MEMBERS), ("log", MEMBERS[1::2])])  # log: the joint polish
def test_a_member_fitted_in_its_family_reaches_its_own_optimum_and_shares_one_program(mgo, residual, members):
    fam = FAMILIES["lambert+trowbridge-reitz+v-groove+fresnel"]
    def family_programs():  # this process's compiled solves of this family (a signature's first item: the spec)
        return [key for key in _solve._solve_single._live if key[0].model == fam]

    before = family_programs()
    for form in members:
        own = brdffit.fit(mgo, form, residual=residual, check_energy=False)
        shared = brdffit.fit(mgo, form, residual=residual, check_energy=False, family=fam)
        assert shared.model == own.model and shared.converged == own.converged, form
        assert set(shared.params) == set(own.params), form
        for name, value in own.params.items():
            assert shared.params[name] == pytest.approx(value, rel=1e-6, abs=1e-12), (form, name)
            se_own, se_shared = own.estimates[name].stderr, shared.estimates[name].stderr
            assert (se_own is None) == (se_shared is None), (form, name)
            if se_own is not None:
                assert se_shared == pytest.approx(se_own, rel=1e-4), (form, name)
        assert shared.unexplained == pytest.approx(own.unexplained, rel=1e-8), form
    # one program for all the members (another test in this process may have compiled it already)
    assert len(set(family_programs()) - set(before)) <= 1 and len(family_programs()) >= 1
