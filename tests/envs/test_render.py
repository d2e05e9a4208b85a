"""Pictures: RGB frames and episode GIFs."""

import numpy as np
import pytest
from PIL import Image

from swarm_marl import swarm_engagement_v0
from swarm_marl.views.render import write_video


def frames(count=4):
    env = swarm_engagement_v0.parallel_env(scenario="paper_s2", render_mode="rgb_array")
    env.reset(seed=0)
    shots = [env.render()]
    for _ in range(count - 1):
        env.step({"commander_0": np.zeros(21, np.float32)})
        shots.append(env.render())
    return shots


def test_rgb_frames_are_uint8_pictures_that_change():
    shots = frames()
    for shot in shots:
        assert shot.dtype == np.uint8 and shot.ndim == 3 and shot.shape[2] == 3
    assert not np.array_equal(shots[0], shots[-1])
    assert len(np.unique(shots[-1].reshape(-1, 3), axis=0)) > 10  # a picture, not a blank


def test_episode_gif(tmp_path):
    path = write_video(frames(), tmp_path / "episode.gif", fps=4)
    with Image.open(path) as gif:
        assert gif.n_frames == 4
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically


def test_unsupported_video_type(tmp_path):
    with pytest.raises(ValueError, match=r"use \.gif or \.mp4"):
        write_video(frames(1), tmp_path / "episode.avi")
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "episode.gif")


def test_render_without_mode_warns_and_returns_none():
    env = swarm_engagement_v0.parallel_env()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_a_reused_renderer_draws_what_a_fresh_one_draws():
    """Frames are blitted over a kept background: nothing of an earlier frame (units,
    ellipses, title) may stay, and a new scenario layout gets a new background."""
    from swarm_marl.engine import SwarmEngagement
    from swarm_marl.views.render import FrameRenderer

    reused = FrameRenderer()
    for scenario in ("paper_s1", "three_fronts"):  # another map and asset
        engine = SwarmEngagement(scenario, num_envs=1, seed=3, commander="scripted:heuristic")
        engine.reset()
        engine.observe()
        for _ in range(3):
            reused.rgb_array(engine)
            engine.step(None, None)
        assert np.array_equal(reused.rgb_array(engine), FrameRenderer().rgb_array(engine))
