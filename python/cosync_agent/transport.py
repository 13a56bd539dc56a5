"""The data plane: iceoryx2 publish-subscribe of `[f64]` slices with the 24-byte
`cosync_StageHeader_v1` user header (docs/protocol.md §3, `shared/runtime/src/transport.rs`).

Points the PyPI binding makes easy to get wrong: the run's root path and prefix and the three
dead-node clean-up flags off in the configuration, signal handling off, the received sample's
element count in `sample.header.number_of_elements` (its `payload().len()` counts bytes), and
every sample released (`delete()`) before the next `receive()`.
"""

import ctypes

from .errors import AgentError

#: The user header's type name, shared with the Rust `StageHeader`.
STAGE_HEADER_TYPE_NAME = "cosync_StageHeader_v1"


class StageHeader(ctypes.Structure):
    """`cosync_StageHeader_v1`: #[repr(C)] run u64, step u64, stage u32, source u32 (24 bytes,
    no padding)."""

    _fields_ = [
        ("run", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("stage", ctypes.c_uint32),
        ("source", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return STAGE_HEADER_TYPE_NAME


class Transport:
    """This process's iceoryx2 node in the run's location; `output` and `input` open ports."""

    def __init__(self, location, node_name, run_id):
        import iceoryx2 as iox2

        self.iox2, self.run_id = iox2, run_id
        config = iox2.config.default()
        g = config.global_cfg
        root = location["root"]
        g.root_path = iox2.Path.new(root if root.endswith("/") else root + "/")
        g.prefix = iox2.FileName.new(location["prefix"])
        g.node.cleanup_dead_nodes_on_creation = False
        g.node.cleanup_dead_nodes_on_destruction = False
        g.service.cleanup_dead_nodes_on_open = False
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(node_name))
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )

    def service(self, spec):
        """Opens (or creates) the service of a `ServiceSpec` with exactly its values."""
        iox2 = self.iox2
        return (
            self.node.service_builder(iox2.ServiceName.new(spec["name"]))
            .publish_subscribe(iox2.Slice[ctypes.c_double])
            .user_header(StageHeader)
            .enable_safe_overflow(False)
            .history_size(0)
            .subscriber_max_buffer_size(spec["buffer"])
            .subscriber_max_borrowed_samples(1)
            .max_publishers(spec["max_publishers"])
            .max_subscribers(spec["max_subscribers"])
            .max_nodes(spec["max_publishers"] + spec["max_subscribers"])
            .open_or_create()
        )

    def output(self, spec, source):
        return Output(self, spec, source)

    def input(self, spec, source_name):
        return Input(self, spec, source_name)

    def close(self):
        """Drops the node (after every port: ports first, then the node)."""
        self.node = None


class Output:
    """A publisher of `len` values per sample, tagged with this participant's index."""

    def __init__(self, transport, spec, source):
        self.service = transport.service(spec)
        self.publisher = (
            self.service.publisher_builder()
            .initial_max_slice_len(max(spec["len"], 1))
            .max_loaned_samples(1)
            .create()
        )
        self.len, self.source, self.run_id = spec["len"], source, transport.run_id

    def publish(self, step, stage, values):
        if len(values) != self.len:
            raise AgentError("publishing %d values, the service takes %d" % (len(values), self.len))
        sample = self.publisher.loan_slice_uninit(self.len)
        h = sample.user_header().contents
        h.run, h.step, h.stage, h.source = self.run_id, step, stage, self.source
        if self.len:
            data = (ctypes.c_double * self.len)(*values)
            ctypes.memmove(sample.payload_ptr, data, 8 * self.len)
        sample.assume_init().send()


class Input:
    """A subscriber to one input port's source."""

    def __init__(self, transport, spec, source_name):
        self.service = transport.service(spec)
        self.subscriber = self.service.subscriber_builder().buffer_size(spec["buffer"]).create()
        self.len, self.source_name, self.run_id = spec["len"], source_name, transport.run_id

    def take(self, step, stage, wait=None):
        """The next sample's values; it must be tagged (run, step, stage). With `wait`, a
        callable, polls until a sample arrives (only the `feedthrough` fault does)."""
        sample = self.subscriber.receive()
        while sample is None and wait is not None:
            wait()
            sample = self.subscriber.receive()
        if sample is None:
            raise AgentError("no sample from %s for step %d, stage %d" % (self.source_name, step, stage))
        try:
            h = sample.user_header().contents
            if (h.run, h.step, h.stage) != (self.run_id, step, stage):
                raise AgentError(
                    "stale or foreign sample from %s: expected run %016x step %d stage %d, got run %016x step %d stage %d"
                    % (self.source_name, self.run_id, step, stage, h.run, h.step, h.stage)
                )
            count = sample.header.number_of_elements
            if count != self.len:
                raise AgentError("sample from %s has %d values, expected %d" % (self.source_name, count, self.len))
            return list((ctypes.c_double * count).from_address(sample.payload_ptr))
        finally:
            sample.delete()
