"""The package's own tests: run against the installed `cosync` (python -m unittest discover
-s python/tests), from the repository's topologies."""

import json
import os
import signal
import tempfile
import unittest

import numpy as np

import cosync

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FIG2 = os.path.join(ROOT, "topologies", "fig2-left.toml")


def bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


class Load(unittest.TestCase):
    def test_a_file_a_text_and_the_default_load(self):
        s = cosync.load(FIG2)
        self.assertEqual(s.nodes, 4)
        with open(FIG2, encoding="utf-8") as f:
            text = f.read()
        self.assertEqual(cosync.load(text).steps, s.steps)
        self.assertEqual(cosync.load().nodes, 4)

    def test_overrides_apply_as_set_does(self):
        s = cosync.load(FIG2, set={"simulation.t_end": 0.5}, seed=3)
        self.assertEqual(s.steps, round(0.5 / s.h))
        self.assertIn("--seed 3", s.overrides)
        t = cosync.load(s, set=["simulation.t_end=0.2"])
        self.assertEqual(t.steps, round(0.2 / s.h))

    def test_bad_input_names_the_field_and_says_exit_code_2(self):
        with self.assertRaises(cosync.InputError) as e:
            cosync.load(FIG2, set={"simulation.h": -1.0})
        self.assertEqual(e.exception.exit_code, 2)
        self.assertIn("simulation.h", str(e.exception))
        with self.assertRaises(cosync.InputError):
            cosync.load("[simulation]\nh = \n")


class Check(unittest.TestCase):
    def test_fig2_left_is_covered_by_theorem_1_and_every_hypothesis_holds(self):
        r = cosync.check(FIG2)
        self.assertTrue(r.all_hold, r.text)
        self.assertIn("Theorem 1", r.result)
        self.assertTrue(r.hypotheses)
        self.assertTrue(all(h.holds for h in r.hypotheses))
        self.assertGreater(r.lambda2, 0.0)
        self.assertIn("λ2", str(r))

    def test_a_failing_hypothesis_is_a_value_with_its_reason(self):
        r = cosync.check(FIG2, set={"node_defaults.controller": "{ mode = \"static\", gain = 0.001 }"})
        self.assertFalse(r.all_hold)
        failing = {h.name: h for h in r.failing}
        self.assertIn("StrongCoupling", failing, r.text)
        self.assertEqual(failing["StrongCoupling"].status, "fails")
        self.assertTrue(failing["StrongCoupling"].why)


class Run(unittest.TestCase):
    def test_in_process_gives_the_files_and_arrays_of_the_run(self):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "out")
            r = cosync.run(FIG2, in_process=True, out=out, steps=400)
            self.assertEqual(r.status, "completed")
            with open(os.path.join(out, "summary.json"), encoding="utf-8") as f:
                on_disk = json.load(f)
            self.assertEqual(sorted(r.summary), sorted(on_disk))
            self.assertEqual(r.summary["sync_error_final"], on_disk["sync_error_final"])
            back = cosync.read_results(out)
            self.assertEqual(back.columns, r.columns)
            self.assertTrue(np.array_equal(bits(back.values), bits(r.values)))
            self.assertTrue(np.array_equal(bits(back.t), bits(r.t)))
            self.assertEqual(r.values.shape, (len(r.t), len(r.columns) - 1))
            self.assertEqual(r["node1.y"].shape, r.t.shape)

    def test_multi_process_gives_the_in_process_numbers(self):
        a = cosync.run(FIG2, in_process=True, steps=200)
        b = cosync.run(FIG2, steps=200)
        self.assertEqual(b.summary["mode"], "multi-process")
        self.assertGreater(b.summary["processes"], 4)
        self.assertTrue(np.array_equal(bits(a.values), bits(b.values)))

    def test_progress_is_called_and_its_exception_stops_the_run(self):
        seen = []
        cosync.run(FIG2, in_process=True, steps=100, record_every=10, progress=lambda k, t, n: seen.append((k, n)))
        self.assertEqual(len(seen), 11)
        self.assertEqual(seen[-1], (100, 100))

        def boom(k, t, n):
            if k >= 20:
                raise RuntimeError("stop here")

        with self.assertRaises(RuntimeError):
            cosync.run(FIG2, in_process=True, steps=1000, record_every=10, progress=boom)

    def test_ctrl_c_stops_at_a_step_boundary_and_keeps_the_rows(self):
        def interrupt(k, t, n):
            if k == 50:
                os.kill(os.getpid(), signal.SIGINT)

        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "out")
            with self.assertRaises(cosync.Interrupted) as e:
                cosync.run(FIG2, in_process=True, out=out, steps=5000, record_every=10, progress=interrupt)
            r = e.exception.result
            self.assertEqual(r.status, "interrupted")
            self.assertLess(len(r.t), 501)
            self.assertEqual(cosync.read_results(out).summary["status"], "interrupted")

    def test_to_pandas(self):
        try:
            import pandas  # noqa: F401
        except ImportError:
            self.fail("pandas is not installed in this environment (.ci/run installs it)")
        r = cosync.run(FIG2, in_process=True, steps=50)
        df = r.to_pandas()
        self.assertEqual(list(df.columns), r.columns[1:])
        self.assertEqual(df.index.name, "t")


class Sweep(unittest.TestCase):
    def test_a_sweep_runs_every_case_and_writes_sweep_csv(self):
        with tempfile.TemporaryDirectory() as d:
            s = cosync.sweep(FIG2, {"node_defaults.controller.gamma": [0.5, 2.0]}, os.path.join(d, "sw"), in_process=True, steps=200)
            self.assertEqual((s.cases, s.failed), (2, 0))
            rows = s.table()
            self.assertEqual([r["status"] for r in rows], ["completed", "completed"])
            self.assertNotEqual(rows[0]["sync_error_final"], rows[1]["sync_error_final"])
            one = cosync.run(FIG2, in_process=True, steps=200, set={"node_defaults.controller.gamma": 0.5})
            case = cosync.read_results(os.path.join(d, "sw", rows[0]["case"]))
            self.assertTrue(np.array_equal(bits(one.values), bits(case.values)))


class Models(unittest.TestCase):
    def test_the_base_classes_declare_what_the_loop_reads(self):
        for cls in (cosync.Plant, cosync.Edge):
            for name in ("state_names", "initial_state", "outputs", "f", "h"):
                self.assertTrue(hasattr(cls, name), (cls, name))
        self.assertIsNone(cosync.Plant.sigma)
        self.assertFalse(cosync.Edge.feedthrough)
        self.assertTrue(issubclass(cosync.ConfigError, ValueError))
        self.assertTrue(issubclass(cosync.InputError, cosync.Error))


if __name__ == "__main__":
    unittest.main()
