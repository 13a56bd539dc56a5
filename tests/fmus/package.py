"""Packages the test FMUs built by scripts/build-test-fmus.sh as .fmu zip files.

Writes, into the directory given as the only argument (its build/ holds the compiled .so):
  vdp2.fmu    FMI 2.0 Model Exchange      vdp3.fmu   FMI 3.0 Model Exchange
  vdp2cs.fmu  FMI 2.0 Co-Simulation
  lure2.fmu   FMI 2.0 Model Exchange, the q = 2 Lur'e plant of tests/fmus/lure2.c
  lure3.fmu   FMI 3.0 Model Exchange, the same
and the malformed FMUs of the bad-input tests (tests/fmu.rs):
  not-a-zip.fmu, no-model-description.fmu, fmi1.fmu (fmiVersion 1.0), no-binary.fmu,
  events.fmu (declares an event indicator), scheduled.fmu (FMI 3.0 ScheduledExecution only).
"""

import os
import sys
import zipfile

# (valueReference = FMI 2.0 index, name, causality, variability, initial, start, derivative of)
VARIABLES = [
    (1, "x1", "local", "continuous", "exact", "2.0", None),
    (2, "x2", "local", "continuous", "exact", "0.0", None),
    (3, "der(x1)", "local", "continuous", "calculated", None, 1),
    (4, "der(x2)", "local", "continuous", "calculated", None, 2),
    (5, "u", "input", "continuous", None, "0.0", None),
    (6, "d", "input", "continuous", None, "0.0", None),
    (7, "y", "output", "continuous", "calculated", None, None),
    (8, "mu", "parameter", "fixed", "exact", "1.0", None),
    (9, "fault", "parameter", "fixed", "exact", "0.0", None),
    (10, "fault_time", "parameter", "fixed", "exact", "1e300", None),
]


# The q = 2 Lur'e plant (tests/fmus/lure2.c): states 1-4, derivatives 5-8, inputs u1 u2 d1 d2,
# outputs y1 y2, parameters c3 c1.
LURE = (
    [(1 + i, f"x{1 + i}", "local", "continuous", "exact", s, None) for i, s in enumerate(["1.0", "0.0", "-1.0", "0.0"])]
    + [(5 + i, f"der(x{1 + i})", "local", "continuous", "calculated", None, 1 + i) for i in range(4)]
    + [(9 + i, n, "input", "continuous", None, "0.0", None) for i, n in enumerate(["u1", "u2", "d1", "d2"])]
    + [(13 + i, f"y{1 + i}", "output", "continuous", "calculated", None, None) for i in range(2)]
    + [
        (15, "c3", "parameter", "fixed", "exact", "0.3333333333333333", None),
        (16, "c1", "parameter", "fixed", "exact", "-1.0", None),
    ]
)


def lure2(identifier, guid):
    """FMI 2.0 Model Exchange description of the q = 2 Lur'e plant."""
    rows = []
    for vr, name, causality, variability, initial, start, der in LURE:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        real = "<Real"
        if start is not None:
            real += f' start="{start}"'
        if der is not None:
            real += f' derivative="{der}"'
        rows.append(f"    <ScalarVariable {attrs}>{real}/></ScalarVariable>")
    unknowns = lambda ixs: "".join(f'<Unknown index="{i}"/>' for i in ixs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Lure2" guid="{guid}"
    generationTool="cosync scripts/build-test-fmus.sh" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="{identifier}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>{unknowns([13, 14])}</Outputs>
    <Derivatives>{unknowns([5, 6, 7, 8])}</Derivatives>
    <InitialUnknowns>{unknowns([5, 6, 7, 8, 13, 14])}</InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def lure3(identifier, token):
    """FMI 3.0 Model Exchange description of the q = 2 Lur'e plant."""
    rows = ['    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>']
    for vr, name, causality, variability, initial, start, der in LURE:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        if start is not None:
            attrs += f' start="{start}"'
        if der is not None:
            attrs += f' derivative="{der}"'
        rows.append(f"    <Float64 {attrs}/>")
    structure = (
        [f'    <Output valueReference="{v}"/>' for v in (13, 14)]
        + [f'    <ContinuousStateDerivative valueReference="{v}"/>' for v in (5, 6, 7, 8)]
        + [f'    <InitialUnknown valueReference="{v}"/>' for v in (5, 6, 7, 8, 13, 14)]
    )
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Lure2" instantiationToken="{token}"
    generationTool="cosync scripts/build-test-fmus.sh">
  <ModelExchange modelIdentifier="{identifier}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
{chr(10).join(structure)}
  </ModelStructure>
</fmiModelDescription>
"""


def cs_attrs(kind):
    return ' canHandleVariableCommunicationStepSize="true"' if kind == "CoSimulation" else ""


def description2(identifier, guid, kind="ModelExchange", version="2.0", indicators=0):
    rows = []
    for vr, name, causality, variability, initial, start, der in VARIABLES:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        real = "<Real"
        if start is not None:
            real += f' start="{start}"'
        if der is not None:
            real += f' derivative="{der}"'
        rows.append(f"    <ScalarVariable {attrs}>{real}/></ScalarVariable>")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="VanDerPol" guid="{guid}"
    generationTool="cosync scripts/build-test-fmus.sh" numberOfEventIndicators="{indicators}">
  <{kind} modelIdentifier="{identifier}"{cs_attrs(kind)}/>
  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.01"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="7"/></Outputs>
    <Derivatives><Unknown index="3"/><Unknown index="4"/></Derivatives>
    <InitialUnknowns><Unknown index="3"/><Unknown index="4"/><Unknown index="7"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def description3(identifier, token, kind="ModelExchange"):
    rows = []
    for vr, name, causality, variability, initial, start, der in VARIABLES:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        if start is not None:
            attrs += f' start="{start}"'
        if der is not None:
            attrs += f' derivative="{der}"'
        rows.append(f"    <Float64 {attrs}/>")
    # FMI 3.0 requires the independent variable.
    rows.insert(0, '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>')
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="VanDerPol" instantiationToken="{token}"
    generationTool="cosync scripts/build-test-fmus.sh">
  <{kind} modelIdentifier="{identifier}"{cs_attrs(kind)}/>
  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.01"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="7"/>
    <ContinuousStateDerivative valueReference="3"/>
    <ContinuousStateDerivative valueReference="4"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="7"/>
  </ModelStructure>
</fmiModelDescription>
"""


def write(path, description=None, binary=None, platform="x86_64-linux"):
    """FMI 2.0 names the platform directory linux64, FMI 3.0 x86_64-linux."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        if description is not None:
            z.writestr("modelDescription.xml", description)
        if binary is not None:
            identifier, so = binary
            z.write(so, f"binaries/{platform}/{identifier}.so")
        z.writestr("documentation/index.html", "<p>cosync test FMU (Van der Pol)</p>\n")


def main():
    out = sys.argv[1]
    so = lambda name: os.path.join(out, "build", f"{name}.so")
    write(f"{out}/vdp2.fmu", description2("vdp2", "{cosync-vdp2-0001}"), ("vdp2", so("vdp2")), "linux64")
    write(f"{out}/vdp3.fmu", description3("vdp3", "{cosync-vdp3-0001}"), ("vdp3", so("vdp3")))
    write(
        f"{out}/vdp2cs.fmu",
        description2("vdp2cs", "{cosync-vdp2cs-0001}", kind="CoSimulation"),
        ("vdp2cs", so("vdp2cs")),
        "linux64",
    )
    write(f"{out}/lure2.fmu", lure2("lure2", "{cosync-lure2-0001}"), ("lure2", so("lure2")), "linux64")
    write(f"{out}/lure3.fmu", lure3("lure3", "{cosync-lure3-0001}"), ("lure3", so("lure3")))
    with open(f"{out}/not-a-zip.fmu", "w") as f:
        f.write("this is not a zip file\n")
    write(f"{out}/no-model-description.fmu", None, ("vdp2", so("vdp2")))
    write(f"{out}/fmi1.fmu", description2("vdp2", "{cosync-vdp2-0001}", version="1.0"), ("vdp2", so("vdp2")))
    write(f"{out}/no-binary.fmu", description2("vdp2", "{cosync-vdp2-0001}"))
    write(f"{out}/events.fmu", description2("vdp2", "{cosync-vdp2-0001}", indicators=1), ("vdp2", so("vdp2")))
    write(
        f"{out}/scheduled.fmu",
        description3("vdp3", "{cosync-vdp3-0001}", kind="ScheduledExecution"),
        ("vdp3", so("vdp3")),
    )


main()
