"""The recorder on its own: a failing disk, a full queue, close after failure (no DDS)."""
import errno

from std_msgs.msg import Float64

from friction_osc_ros.logs import load_log
from friction_osc_ros.ros import recorder as recorder_module
from friction_osc_ros.ros.qos import topic_qos
from friction_osc_ros.ros.recorder import McapRecorder


class FailingStream:
    """A file that takes `budget` bytes, then fails as a full disk does."""

    def __init__(self, stream, budget):
        self.stream, self.budget = stream, budget

    def write(self, data):
        if self.budget < len(data):
            raise OSError(errno.ENOSPC, 'No space left on device')
        self.budget -= len(data)
        return self.stream.write(data)

    def __getattr__(self, name):
        return getattr(self.stream, name)


def test_a_failed_write_stops_recording_counts_drops_and_close_does_not_raise(tmp_path):
    path = tmp_path / 'x.mcap'
    rec = McapRecorder(str(path), {'friction_osc_ros': {'parameters': '{}'}})
    rec.add_topic('/joint_states_like', Float64, topic_qos())
    rec._writer._Writer__stream = FailingStream(rec._file, 20_000)  # fault injection
    for k in range(30_000):
        rec.write('/joint_states_like', Float64(data=float(k)), k * 1_000_000)
    rec._thread.join(timeout=0.5)
    rec.close()
    assert rec.error is not None and 'No space left' in rec.error
    assert rec.dropped > 0
    assert rec.recorded < 30_000 and rec.recorded + rec.dropped == 30_000
    rec.write('/joint_states_like', Float64(data=1.0), 0)  # after close: counted, no error
    assert path.stat().st_size > 0


def test_the_queue_is_bounded(tmp_path, monkeypatch):
    monkeypatch.setattr(recorder_module, 'QUEUE_LIMIT', 10)
    rec = McapRecorder(str(tmp_path / 'q.mcap'))
    rec.add_topic('/a', Float64, topic_qos())
    with rec._lock:  # hold the writer thread: the queue fills
        for k in range(100):
            rec.write('/a', Float64(data=float(k)), k)
        assert rec.dropped >= 89
    rec.close()
    assert rec.recorded + rec.dropped == 100 and rec.recorded == rec.counts['/a']


def test_a_finalised_file_reads_back(tmp_path):
    from sensor_msgs.msg import JointState
    path = tmp_path / 'ok.mcap'
    rec = McapRecorder(str(path))
    rec.add_topic('/joint_states', JointState, topic_qos())
    for k in range(1, 101):
        msg = JointState(name=['mass'], position=[k * 1.0], velocity=[0.0], effort=[0.0])
        msg.header.stamp.nanosec = k * 1000
        rec.write('/joint_states', msg, k * 1000)
    rec.close()
    log = load_log(str(path))
    assert rec.error is None and log.warnings == [] and list(log.x) == [float(k)
                                                                        for k in range(1, 101)]
