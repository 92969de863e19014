"""``tools/diagnose_imagenav_policy.py``: its probes are valid eval settings, and adding probes to an earlier JSON
keeps the earlier rows."""

from __future__ import annotations


def test_every_probe_is_a_valid_eval_setting(load_tool):
    from fpg_gym.tasks.imagenav.settings import ImageNavEvalSettings
    from fpg_gym.wrappers import FPGConfig

    tool = load_tool("diagnose_imagenav_policy")
    for name, (changes, waypoint_index) in tool.PROBES.items():
        settings = ImageNavEvalSettings(route_set="validation", **changes)
        assert len(settings.methods) == 1 and name.startswith(settings.methods[0])
        FPGConfig(**settings.sampler_overrides)  # the overrides are FPGConfig fields with valid values
        assert waypoint_index is None or 0 <= waypoint_index < 8
    assert tool.PROBES["nomad, noise drawn once per episode"][0]["sampler_overrides"] == {"noise_per": "episode"}


def test_probes_run_now_are_added_to_the_earlier_rows(load_tool):
    merge = load_tool("diagnose_imagenav_policy").merge_closed_loop
    earlier = {"a": {"n": 1}, "b": {"n": 2}}
    merged, copied = merge(earlier, {"c": {"n": 3}})
    assert list(merged) == ["a", "b", "c"] and copied == ["a", "b"] and merged["a"] == {"n": 1}
    merged, copied = merge(earlier, {"b": {"n": 20}})  # a probe run again replaces its earlier row, in place
    assert list(merged) == ["a", "b"] and merged["b"] == {"n": 20} and copied == ["a"]
