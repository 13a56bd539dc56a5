//! The notebook `examples/python/fig2-left.ipynb` (load, check, run, plot, sweep γ from
//! Python) executes from its first cell to its last with nbclient and the venv's ipykernel;
//! a cell that raises fails the test, naming it.

use std::path::Path;
use std::process::{Command, Stdio};

#[test]
#[ignore = "needs Python with the cosync package, nbclient and ipykernel; .ci/run runs it"]
fn needs_python_the_notebook_runs_every_cell() {
    let py = crate::agents::python();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/python");
    let script = r#"
import sys, nbformat, nbclient
path, where = sys.argv[1], sys.argv[2]
nb = nbformat.read(path, as_version=4)
client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": where}})
client.execute()
cells = [c for c in nb.cells if c.cell_type == "code"]
errors = [o for c in cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
assert not errors, errors
images = sum(1 for c in cells for o in c.get("outputs", []) if "image/png" in o.get("data", {}))
print("cells", len(cells), "images", images)
"#;
    let out = Command::new(py)
        .args(["-c", script])
        .arg(dir.join("fig2-left.ipynb"))
        .arg(&dir)
        .env("MPLBACKEND", "module://matplotlib_inline.backend_inline")
        .stdin(Stdio::null())
        .output()
        .expect("run python");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        out.status.success(),
        "the notebook failed:\n{stderr}\n{stdout}"
    );
    let (cells, images) = stdout
        .split_whitespace()
        .collect::<Vec<_>>()
        .chunks(2)
        .fold((0, 0), |(c, i), kv| match kv {
            ["cells", n] => (n.parse().unwrap_or(0), i),
            ["images", n] => (c, n.parse().unwrap_or(0)),
            _ => (c, i),
        });
    assert_eq!(cells, 4, "{stdout}");
    assert_eq!(images, 2, "the two figures: {stdout}");
}
