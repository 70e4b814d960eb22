"""The open registry: register_scenario, and configs of scenarios that are not registered."""

from dataclasses import replace

import pytest

from mpic.scenarios import registry
from mpic.scenarios.config import to_toml
from mpic.scenarios.registry import SCENARIOS, force_foam, load_config, register_scenario


@pytest.fixture
def restore_registry():
    before = dict(SCENARIOS)
    yield
    SCENARIOS.clear()
    SCENARIOS.update(before)


def test_register_scenario_adds_a_factory_and_as_a_decorator(restore_registry):
    def soft():
        base = force_foam()
        return replace(base, name="foam-soft",
                       environment=replace(base.environment, stiffness=300.0))

    assert register_scenario("foam-soft", soft) is soft
    assert SCENARIOS["foam-soft"] is soft

    @register_scenario("foam-long")
    def long():
        return replace(force_foam(), name="foam-long", duration=4.0)

    assert SCENARIOS["foam-long"]().duration == 4.0
    # a config naming it is completed from it
    assert registry.load_config is load_config


def test_register_scenario_refuses_what_would_go_wrong_later(restore_registry):
    with pytest.raises(ValueError, match="already registered"):
        register_scenario("force-foam", force_foam)
    register_scenario("force-foam", force_foam, replace_existing=True)
    with pytest.raises(ValueError, match="expected a config named 'other'"):
        register_scenario("other", force_foam)
    with pytest.raises(ValueError, match="no spaces"):
        register_scenario("my task", force_foam)
    with pytest.raises(ValueError, match="expected it to return a ScenarioConfig"):
        register_scenario("none", lambda: None)
    with pytest.raises(ValueError, match="callable"):
        register_scenario("x", 3)
    bad = lambda: replace(force_foam(), name="bad", duration=0.001)  # noqa: E731
    with pytest.raises(ValueError, match="duration"):
        register_scenario("bad", bad)
    assert "bad" not in SCENARIOS


def test_a_complete_file_of_an_unregistered_scenario_loads_without_a_name_to_fill_it(tmp_path):
    cfg = replace(force_foam(), name="my-own", duration=1.5)
    path = tmp_path / "mine.toml"
    path.write_text(to_toml(cfg))
    assert load_config(path) == cfg
    # a partial one has nothing to be filled from
    path.write_text('name = "my-own"\nduration = 1.5\n')
    with pytest.raises(ValueError, match="not a registered scenario"):
        load_config(path)


def test_the_arm_scenarios_are_the_paper_tasks_on_other_arms():
    for name, model, base in (("force-foam-iiwa14", "iiwa14", "force-foam"),
                              ("force-foam-ur5e", "ur5e", "force-foam"),
                              ("chalk-iiwa14", "iiwa14", "chalk")):
        cfg, ref = SCENARIOS[name](), SCENARIOS[base]()
        assert cfg.name == name and cfg.robot.model == model
        env = ref.environment
        if name == "chalk-iiwa14":  # the board 5 cm closer: scaled to the iiwa's reach
            env = replace(env, point=(registry.IIWA_BOARD_X,) + env.point[1:])
            assert cfg.robot.start_position[0] == pytest.approx(registry.IIWA_BOARD_X - 0.003)
        assert cfg.environment == env and cfg.reference == ref.reference
        assert cfg.mpc == ref.mpc and cfg.model == ref.model
        assert cfg.robot.kp is None and cfg.robot.ik_seed is None  # the arm's own
