"""
render: GIF and MP4 of a bag, frame counts, the tool drawn where the geometry puts it.

Independent expectations: frame counts as fps x (end - start) / speed, counted back by Pillow
(GIF) and by ffmpeg's own decoder (MP4); the tool's pixel from a hand calculation of two
poses (home: upper arm vertical, forearm horizontal, so the tool is L = d4 + tool z ahead of
the shoulder and d2 above it, lengths read from config/parabot.yaml) put through the views'
documented linear map (pixel = centre + scale * (u, -v)); a bag without /joint_states is
refused with one line and exit status 2, leaving no file.
"""

import math
from pathlib import Path
import subprocess
import sys

import imageio_ffmpeg
import numpy as np
from parabot_control import bag
from parabot_control.render import Renderer, TOOL_COLOR
from parabot_model import load_robot
from PIL import Image
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String
import yaml

ROOT = Path(__file__).resolve().parents[1]
DEMO_BAG = ROOT / 'bags' / 'demo'


def run_render(*args):
    return subprocess.run([sys.executable, '-m', 'parabot_control.render', *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_gif_frame_count_is_fps_times_duration(tmp_path):
    out = tmp_path / 'arm.gif'
    res = run_render(DEMO_BAG, '--out', out, '--fps', 10, '--start', 2.0, '--end', 6.0)
    assert res.returncode == 0, res.stderr
    with Image.open(out) as im:
        assert im.n_frames == 40                       # 10 fps x 4 s
        assert im.info['duration'] == 100              # ms per frame
    assert out.stat().st_size <= 2_000_000


def test_mp4_frame_count_is_fps_times_duration_over_speed(tmp_path):
    out = tmp_path / 'arm.mp4'
    res = run_render(DEMO_BAG, '--out', out, '--fps', 15, '--speed', 2.0,
                     '--start', 1.0, '--end', 7.0)
    assert res.returncode == 0, res.stderr
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 45                                # 15 fps x 6 s / 2
    assert seconds == pytest.approx(3.0, abs=0.1)


@pytest.mark.parametrize('q1', [0.0, math.pi / 2])
def test_the_tool_is_drawn_at_its_hand_computed_place(q1):
    with open(ROOT / 'config' / 'parabot.yaml') as f:
        cfg = yaml.safe_load(f)
    d2 = cfg['lengths_m']['d2']
    L = cfg['lengths_m']['d4'] + cfg['tool']['xyz'][2]
    robot = load_robot(ROOT / 'config' / 'parabot.yaml')
    renderer = Renderer(robot)
    q = np.array([q1, -math.pi / 2, -math.pi, 0.0])    # home with joint1 at q1
    img = renderer.draw(q, np.zeros(4), 0.0, 1.0)
    a = np.asarray(img)
    side, top = renderer.layout.side, renderer.layout.top
    # side view: the tool L out from the base axis, d2 up; top view: L along (cos q1, sin q1)
    expected = {'side': (side.cx + side.scale * L, side.cy - side.scale * d2),
                'top': (top.cx + top.scale * L * math.cos(q1),
                        top.cy - top.scale * L * math.sin(q1))}
    for view, (ex, ey) in zip((side, top), (expected['side'], expected['top'])):
        window = a[view.top:view.top + view.height, view.left:view.left + view.width]
        mask = np.all(window == np.array(TOOL_COLOR, dtype=np.uint8), axis=-1)
        ys, xs = np.nonzero(mask)
        assert len(xs) > 10, f'{view.name}: no tool dot'
        assert xs.mean() + view.left == pytest.approx(ex, abs=1.0), view.name
        assert ys.mean() + view.top == pytest.approx(ey, abs=1.0), view.name


def test_a_bag_without_joint_states_is_one_line_and_exit_2(tmp_path):
    bag_dir = tmp_path / 'no_states'
    with bag.BagWriter(bag_dir) as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String')
        for k in range(3):
            writer.write('/chatter', serialize_message(String(data=f'm{k}')), 1_000_000 * k)
    out = tmp_path / 'arm.gif'
    res = run_render(bag_dir, '--out', out)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('render: ') and '/joint_states' in lines[0]
    assert not out.exists() and not list(tmp_path.glob('.arm*'))


def test_a_wrong_extension_is_refused(tmp_path):
    res = run_render(DEMO_BAG, '--out', tmp_path / 'arm.avi')
    assert res.returncode == 2
    assert '.gif or .mp4' in res.stderr


def test_the_committed_demo_animation_is_fresh(tmp_path):
    """
    bags/demo/arm.gif, shown in the README, is what render makes of bags/demo today.

    It is what `make demo` would write: 12 fps, <= 2 MB, one frame per 1/12 s of the bag.
    """
    out = tmp_path / 'arm.gif'
    res = run_render(DEMO_BAG, '--out', out)
    assert res.returncode == 0, res.stderr
    with open(DEMO_BAG / 'metadata.yaml') as f:
        duration_ns = yaml.safe_load(f)['rosbag2_bagfile_information']['duration']['nanoseconds']
    with Image.open(out) as im:
        # the bag's span is the /joint_states span to within one sample (the stream is 50 Hz)
        assert abs(im.n_frames - 12 * duration_ns / 1e9) <= 1.0
    assert out.stat().st_size <= 2_000_000
    assert out.read_bytes() == (DEMO_BAG / 'arm.gif').read_bytes(), \
        'bags/demo/arm.gif is stale: python -m parabot_control.render bags/demo --out ' \
        'bags/demo/arm.gif'
