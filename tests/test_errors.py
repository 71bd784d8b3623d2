"""Every LvibraError pickles whole (an error raised in a worker process reaches the command)."""

from __future__ import annotations

import inspect
import pickle

from lvibra import errors

EXAMPLES = {
    errors.CellSpecError: ("grid.pitch must be > 0", "grid.pitch", "cell.toml"),
    errors.UnreachablePoseError: ("c3", 0.002, 0.1, 300, 4, "grid.origin", [0.1, 0.2, 0.3]),
    errors.CollisionError: ("move c0->c3", ("link7", "table"), "at 0.4 s"),
    errors.OutputInUseError: ("p.npz", "p.npz.lock"),
    errors.TrainingInterrupted: ("p.checkpoint.npz", 10, 20, 15),
    errors.ParameterError: ("tables", "must be 'all' or a count"),
}


def test_every_lvibra_error_pickles_whole():
    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, errors.LvibraError)]
    assert errors.WorkerLost in classes and errors.ParameterError in classes
    for cls in classes:
        error = cls(*EXAMPLES.get(cls, ("what went wrong",)))
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is cls and str(back) == str(error) and back.__dict__ == error.__dict__, cls
