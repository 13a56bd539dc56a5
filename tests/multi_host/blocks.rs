//! Blocks beside participants on another host: blocks run on the coordinator's machine and
//! read and drive participants on a host daemon through the relay, as any participant's
//! inputs cross hosts; the split run gives the one-host and the in-process run's bytes.

use super::attempts::{ran_on_b, three_ways};
use super::{Daemon, Netns, fig2_left_split, gen_key};

/// fig2-left with nodes 2 and 4 on b and the blocks of examples/blocks/fig2-left-blocks.toml:
/// the delay reads node 2 (on b) and drives what edge 1 carries to node 1 (here); the
/// saturated sine is added to node 1's input (here) and to node 2's (on b).
#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_blocks_reading_and_driving_another_hosts_nodes_give_the_one_host_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("bk");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let hosts = format!(
        "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"b.key\" }}\n",
        daemon.endpoint
    );
    let topo = fig2_left_split(dir.path(), &hosts, &[2, 4]);
    let example = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/blocks/fig2-left-blocks.toml"
    );
    let example = std::fs::read_to_string(example).expect("the blocks example");
    let blocks = &example[example.find("\n# Blocks").expect("its blocks section")..];
    let mut text = std::fs::read_to_string(&topo).unwrap();
    text.push_str(blocks);
    text.push_str("\n[[connection]]\nfrom = \"sat1.y\"\nto = \"node2.u\"\n");
    std::fs::write(&topo, text).unwrap();
    let extra = ["--steps", "300", "--set", "simulation.record_every=1"];
    let three = three_ways(dir.path(), "blocks", &topo, &extra);
    assert_eq!(
        ran_on_b(&three.split, &ns),
        ["exo2", "exo4", "node2", "node4"]
    );
}
