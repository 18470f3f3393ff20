"""The Python module against the C++ run (bit for bit), its errors, and a sweep of dent depth
against ball speed plotted into a PNG. Run by ctest: python3 -m unittest test_python, with
PYTHONPATH holding the module and PBDEFORM_EXAMPLES, PBDEFORM_REFERENCE_DIR, PBDEFORM_FRAMES
and PBDEFORM_OUT set."""
import json
import os
import sys
import tempfile
import unittest

sys.path.append("/usr/lib/python3/dist-packages")  # Debian's NumPy beside a venv's python
import numpy as np

import pbdeform

EXAMPLES = os.environ.get("PBDEFORM_EXAMPLES", "examples")
REFERENCE = os.environ.get("PBDEFORM_REFERENCE_DIR", ".")
FRAMES = int(os.environ.get("PBDEFORM_FRAMES", "60"))
OUT = os.environ.get("PBDEFORM_OUT", tempfile.gettempdir())


def reference_run(scene):
    """The C++ run's bytes, and ours in the same layout (bodies in order: particles, skin)."""
    world = pbdeform.World.load(os.path.join(EXAMPLES, scene + ".json"))
    world.step(frames=FRAMES)
    parts = []
    for b in range(world.body_count):
        parts.append(world.positions(b).tobytes())
        try:
            parts.append(world.skin_vertices(b).tobytes())
        except RuntimeError as e:
            assert "no skin" in str(e)
    with open(os.path.join(REFERENCE, scene + ".ref"), "rb") as f:
        return f.read(), b"".join(parts)


class Agreement(unittest.TestCase):
    def test_impact_matches_cpp_bit_for_bit(self):
        want, got = reference_run("impact")
        self.assertEqual(len(want), len(got))
        self.assertTrue(want == got, "the Python run differs from the C++ run")

    def test_skinned_cube_matches_cpp_bit_for_bit(self):
        want, got = reference_run("skinned_cube")
        self.assertEqual(len(want), len(got))
        self.assertTrue(want == got, "the Python run differs from the C++ run")


class Api(unittest.TestCase):
    def setUp(self):
        self.world = pbdeform.World.load(os.path.join(EXAMPLES, "skinned_cube.json"))

    def test_arrays_have_shape_and_type(self):
        p = self.world.positions("cube")
        self.assertEqual(p.shape, (self.world.particle_count("cube"), 3))
        self.assertEqual(p.dtype, np.float32)
        v = self.world.skin_vertices("cube")
        t = self.world.skin_triangles("cube")
        self.assertEqual(v.shape[1], 3)
        self.assertEqual(t.shape[1], 3)
        self.assertLess(int(t.max()), v.shape[0])
        n = self.world.skin_normals("cube")
        self.assertTrue(np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-3))
        self.assertEqual(self.world.body_names, ["cube"])

    def test_an_empty_world_steps(self):
        world = pbdeform.World(gravity=(0, -9.81, 0))
        self.assertEqual(world.body_count, 0)
        # An empty world steps and its time advances by whole frames.
        world.step(dt=0.01, frames=10)
        self.assertAlmostEqual(world.time, 0.1, places=6)

    def test_errors_are_value_errors_with_the_message(self):
        with self.assertRaises(ValueError) as e:
            pbdeform.World.load("/nonexistent/scene.json")
        self.assertIn("scene.json", str(e.exception))
        bad = os.path.join(OUT, "bad_scene.json")
        with open(bad, "w") as f:
            f.write('{"format": "pbdeform/scene@1", "bodies": [{"lattice": {"min": [0,0,0]}}]}')
        with self.assertRaises(ValueError) as e:
            pbdeform.World.load(bad)
        self.assertIn("/bodies/0", str(e.exception))
        with self.assertRaises(ValueError):
            self.world.step(dt=-1)
        with self.assertRaises(ValueError):
            self.world.step(dt=float("nan"))
        with self.assertRaises(ValueError):
            self.world.positions("no such body")
        with self.assertRaises(ValueError):
            self.world.positions(7)
        with self.assertRaises(ValueError):
            self.world.set_kinematic_target(0, (0, 0, 0))  # the ground is fixed
        with self.assertRaises(ValueError):
            self.world.collider_position(99)
        with self.assertRaises(ValueError):
            self.world.apply_impulse("cube", 0, (float("nan"), 0, 0))
        with self.assertRaises(ValueError):
            self.world.restore_snapshot(b"garbage")
        # The world is unchanged by all of that.
        self.assertEqual(self.world.time, 0.0)

    def test_snapshot_round_trip(self):
        snap = self.world.save_snapshot()
        self.world.step(frames=5)
        later = self.world.positions("cube")
        self.world.restore_snapshot(snap)
        self.world.step(frames=5)
        self.assertTrue(np.array_equal(later, self.world.positions("cube")))

    def test_ray_cast_hits_the_cube_from_above(self):
        c = self.world.center_of_mass("cube")
        hit = self.world.ray_cast((c[0], c[1] + 10, c[2]), (0, -1, 0))
        self.assertIsNotNone(hit)
        self.assertEqual(hit["body"], 0)
        top = float(self.world.positions("cube")[:, 1].max())
        self.assertGreater(hit["point"][1], c[1])
        self.assertLess(abs(hit["point"][1] - top), 0.05)
        self.assertIsNone(self.world.ray_cast((c[0] + 100, c[1] + 10, c[2]), (0, -1, 0)))


    def test_contact_events_follow_each_touch(self):
        # The cube drops onto the ball, then bounces on the ground: each pair's events run
        # began, persisted..., ended, and the ground pushes up.
        state = {}
        for _ in range(120):
            self.world.step()
            for e in self.world.contact_events():
                before = state.get(e["collider"], "ended")
                if e["kind"] == "began":
                    self.assertEqual(before, "ended")
                else:
                    self.assertIn(before, ("began", "persisted"))
                state[e["collider"]] = e["kind"]
                if e["collider"] == 0 and e["kind"] != "ended":
                    self.assertGreater(e["impulse"][1], 0)
        self.assertIn(0, state)
        self.assertIn(1, state)

    def test_removal(self):
        self.world.remove_body("cube")
        self.assertEqual(self.world.body_count, 0)
        with self.assertRaises(ValueError):
            self.world.positions("cube")
        self.world.remove_collider(0)
        self.assertEqual(self.world.collider_count, 1)
        self.world.step()


class Sweep(unittest.TestCase):
    """The dented door struck at several speeds: the dent deepens with speed."""

    def test_dent_depth_against_ball_speed(self):
        with open(os.path.join(EXAMPLES, "dented_door.json")) as f:
            scene = json.load(f)
        speeds = [1.0, 2.0, 3.0, 4.5, 6.0]
        depths = []
        for speed in speeds:
            s = json.loads(json.dumps(scene))
            ball = next(c for c in s["colliders"] if c.get("type") == "sphere")
            ball["velocity"] = [0, -speed, 0]
            s["duration"] = 1.0
            path = os.path.join(OUT, "sweep_%g.json" % speed)
            with open(path, "w") as f:
                json.dump(s, f)
            world = pbdeform.World.load(path)
            rest = world.positions("door")
            world.step(frames=int(round(1.0 / world.frame_dt)))
            depths.append(float((rest[:, 1] - world.positions("door")[:, 1]).max()))
        for slower, faster in zip(depths, depths[1:]):
            self.assertGreater(faster, slower)
        self.assertGreater(depths[-1], 0.01)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5), dpi=100)
        ax.plot(speeds, [d * 100 for d in depths], "o-")
        ax.set_xlabel("ball speed (m/s)")
        ax.set_ylabel("permanent dent (cm)")
        ax.set_title("dented_door.json, 1 kg ball, after 1 s")
        ax.grid(True, alpha=0.3)
        png = os.path.join(OUT, "dent_sweep.png")
        fig.tight_layout()
        fig.savefig(png)
        self.assertGreater(os.path.getsize(png), 1000)
        print("\ndent depth (cm) by speed:", {s: round(d * 100, 2) for s, d in zip(speeds, depths)}, "->", png)


if __name__ == "__main__":
    unittest.main()
