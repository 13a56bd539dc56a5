"""Packages the test FMUs built by scripts/build-test-fmus.sh as .fmu zip files.

Writes, into the directory given as the only argument (its build/ holds the compiled .so):
  vdp2.fmu    FMI 2.0 Model Exchange      vdp3.fmu   FMI 3.0 Model Exchange
  vdp2cs.fmu  FMI 2.0 Co-Simulation
  lure2.fmu   FMI 2.0 Model Exchange, the q = 2 Lur'e plant of tests/fmus/lure2.c
  lure3.fmu   FMI 3.0 Model Exchange, the same
  timed2.fmu  FMI 2.0 Model Exchange, Van der Pol with a scheduled bias (time events)
  timed3.fmu  FMI 3.0 Model Exchange, the same
  relay2.fmu  FMI 2.0 Model Exchange, Van der Pol with a relay (state events)
  relay3.fmu  FMI 3.0 Model Exchange, the same
  hyst2.fmu   FMI 2.0 Model Exchange, Van der Pol with a hysteresis relay switched at step
              events (completedIntegratorStep asks for event mode)
  hyst3.fmu   FMI 3.0 Model Exchange, the same
  (timed, relay and hyst declare canGetAndSetFMUstate and canSerializeFMUstate, FMI 3.0
  canGetAndSetFMUState and canSerializeFMUState: their whole state serialises)
  relaynostate2.fmu FMI 2.0 Model Exchange, relay2's model without the FMU state functions
  nominal2.fmu FMI 2.0 Model Exchange, timed2's model with nominals 4, then 0.25 from t = 1.3
  nominal3.fmu FMI 3.0 Model Exchange, the same
  badnominal2.fmu FMI 2.0 Model Exchange, vdp2's model with a nominal of 0 for x2 (bad input)
Every FMI 2.0 Model Exchange description but hyst2's says completedIntegratorStepNotNeeded
(their completedIntegratorStep never asks for an event); hyst3's says
needsCompletedIntegratorStep (FMI 3.0's default is not needed).
and the malformed FMUs of the bad-input tests (tests/fmu.rs):
  not-a-zip.fmu, no-model-description.fmu, fmi1.fmu (fmiVersion 1.0), no-binary.fmu,
  events.fmu (declares an event indicator), scheduled.fmu (FMI 3.0 ScheduledExecution only).
and the test FMUs of FMUs as blocks (tests/fmus/blocks.c; shared/fmu/tests/blocks.rs):
  source2.fmu, gain2.fmu, lag2.fmu, sensor2.fmu   FMI 2.0 Model Exchange
  source3.fmu, gain3.fmu, lag3.fmu, sensor3.fmu   FMI 3.0 Model Exchange
  source2cs.fmu, gain2cs.fmu, lag2cs.fmu, sensor2cs.fmu, lag3cs.fmu   Co-Simulation
  lagnodeps2.fmu  lag2 whose output declares no dependencies (so depends on everything)
and the hostile FMUs of tests/hostile.rs:
  hang.fmu (its library's constructor never returns), segv-instantiate.fmu (instantiating
  crashes), deep.fmu (modelDescription.xml nests 200,000 elements deep, stored: 1.4 MB),
  bomb.fmu (a member that unpacks to 1 GiB, sizes declared), bomb-liar.fmu (the same member
  declaring 1 KiB).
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
  <ModelExchange modelIdentifier="{identifier}" completedIntegratorStepNotNeeded="true"/>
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


def me2_attrs(kind, step_events, state=False):
    """FMI 2.0's completedIntegratorStep is needed unless the description says otherwise."""
    attrs = ' completedIntegratorStepNotNeeded="true"' if kind == "ModelExchange" and not step_events else ""
    return attrs + (' canGetAndSetFMUstate="true" canSerializeFMUstate="true"' if state else "")


def me3_attrs(kind, step_events, state=False):
    """FMI 3.0's is not needed unless the description says so."""
    attrs = ' needsCompletedIntegratorStep="true"' if kind == "ModelExchange" and step_events else ""
    return attrs + (' canGetAndSetFMUState="true" canSerializeFMUState="true"' if state else "")


def description2(
    identifier, guid, kind="ModelExchange", version="2.0", indicators=0, step_events=False, nominal=None, state=False
):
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
        if nominal is not None and vr in (1, 2):
            real += f' nominal="{nominal}"'
        rows.append(f"    <ScalarVariable {attrs}>{real}/></ScalarVariable>")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="VanDerPol" guid="{guid}"
    generationTool="cosync scripts/build-test-fmus.sh" numberOfEventIndicators="{indicators}">
  <{kind} modelIdentifier="{identifier}"{cs_attrs(kind)}{me2_attrs(kind, step_events, state)}/>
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


def description3(identifier, token, kind="ModelExchange", indicators=0, step_events=False, nominal=None, state=False):
    rows = []
    variables = VARIABLES + ([(11, "z", "local", "continuous", "calculated", None, None)] if indicators else [])
    for vr, name, causality, variability, initial, start, der in variables:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        if start is not None:
            attrs += f' start="{start}"'
        if der is not None:
            attrs += f' derivative="{der}"'
        if nominal is not None and vr in (1, 2):
            attrs += f' nominal="{nominal}"'
        rows.append(f"    <Float64 {attrs}/>")
    # FMI 3.0 requires the independent variable.
    rows.insert(0, '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>')
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="VanDerPol" instantiationToken="{token}"
    generationTool="cosync scripts/build-test-fmus.sh">
  <{kind} modelIdentifier="{identifier}"{cs_attrs(kind)}{me3_attrs(kind, step_events, state)}/>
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
{'    <EventIndicator valueReference="11"/>' + chr(10) if indicators else ""}  </ModelStructure>
</fmiModelDescription>
"""


def write(path, description=None, binary=None, platform="x86_64-linux", compression=zipfile.ZIP_DEFLATED):
    """FMI 2.0 names the platform directory linux64, FMI 3.0 x86_64-linux."""
    with zipfile.ZipFile(path, "w", compression) as z:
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
    # Van der Pol with a scheduled bias: time events at t = 1.3 and 2.7 (tests/fmus/vdp.c).
    write(
        f"{out}/timed2.fmu",
        description2("timed2", "{cosync-timed2-0001}", state=True),
        ("timed2", so("timed2")),
        "linux64",
    )
    write(f"{out}/timed3.fmu", description3("timed3", "{cosync-timed3-0001}", state=True), ("timed3", so("timed3")))
    # Van der Pol with a relay: state events where x1 crosses 0 (tests/fmus/vdp.c).
    write(
        f"{out}/relay2.fmu",
        description2("relay2", "{cosync-relay2-0001}", indicators=1, state=True),
        ("relay2", so("relay2")),
        "linux64",
    )
    write(
        f"{out}/relay3.fmu",
        description3("relay3", "{cosync-relay3-0001}", indicators=1, state=True),
        ("relay3", so("relay3")),
    )
    # relay2's model without the FMU state functions (tests/fmu_resume.rs: its resume is refused).
    write(
        f"{out}/relaynostate2.fmu",
        description2("relaynostate2", "{cosync-relaynostate2-0001}", indicators=1),
        ("relaynostate2", so("relaynostate2")),
        "linux64",
    )
    # Van der Pol with a hysteresis relay switched at step events (tests/fmus/vdp.c).
    write(
        f"{out}/hyst2.fmu",
        description2("hyst2", "{cosync-hyst2-0001}", step_events=True, state=True),
        ("hyst2", so("hyst2")),
        "linux64",
    )
    write(
        f"{out}/hyst3.fmu",
        description3("hyst3", "{cosync-hyst3-0001}", step_events=True, state=True),
        ("hyst3", so("hyst3")),
    )
    # timed2's model with nominals 4, then 0.25 from its first time event (tests/fmus/vdp.c).
    write(
        f"{out}/nominal2.fmu",
        description2("nominal2", "{cosync-nominal2-0001}", nominal="4.0"),
        ("nominal2", so("nominal2")),
        "linux64",
    )
    write(
        f"{out}/nominal3.fmu",
        description3("nominal3", "{cosync-nominal3-0001}", nominal="4.0"),
        ("nominal3", so("nominal3")),
    )
    write(
        f"{out}/badnominal2.fmu",
        description2("badnominal2", "{cosync-badnominal2-0001}"),
        ("badnominal2", so("badnominal2")),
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

    write(f"{out}/hang.fmu", description2("vdp2hang", "{cosync-vdp2-0001}"), ("vdp2hang", so("vdp2hang")), "linux64")
    write(
        f"{out}/segv-instantiate.fmu",
        description2("vdp2segv", "{cosync-vdp2-0001}"),
        ("vdp2segv", so("vdp2segv")),
        "linux64",
    )
    deep = '<fmiModelDescription fmiVersion="2.0">' + "<a>" * 200_000 + "</a>" * 200_000 + "</fmiModelDescription>"
    # Stored, not deflated: deflated it is refused by the ratio limit before its depth is seen.
    write(f"{out}/deep.fmu", deep, ("vdp2", so("vdp2")), "linux64", zipfile.ZIP_STORED)
    bomb(f"{out}/bomb.fmu", so("vdp2"), honest=True)
    bomb(f"{out}/bomb-liar.fmu", so("vdp2"), honest=False)
    blocks(out, so)


# FMUs as blocks (tests/fmus/blocks.c): value references = FMI 2.0 indices where an index is
# used (outputs, dependencies, derivatives); the source's parameters follow its output.
# (vr, name, causality, variability, initial, start, derivative of, type)
BLOCKS = {
    "source": (
        [
            (1, "y", "output", "continuous", "calculated", None, None, "Real"),
            (3, "amplitude", "parameter", "fixed", "exact", "1.0", None, "Real"),
            (6, "omega", "parameter", "fixed", "exact", "1.0", None, "Real"),
        ],
        {1: ""},
        [],
    ),
    "gain": (
        [
            (1, "y", "output", "continuous", "calculated", None, None, "Real"),
            (2, "u", "input", "continuous", None, "0.0", None, "Real"),
            (3, "k", "parameter", "fixed", "exact", "2.0", None, "Real"),
        ],
        {1: "2"},
        [],
    ),
    "lag": (
        [
            (1, "y", "output", "continuous", "calculated", None, None, "Real"),
            (2, "u", "input", "continuous", None, "0.0", None, "Real"),
            (3, "tau", "parameter", "fixed", "exact", "0.5", None, "Real"),
            (4, "x", "local", "continuous", "exact", "0.25", None, "Real"),
            (5, "der(x)", "local", "continuous", "calculated", None, 4, "Real"),
        ],
        {1: "4"},
        [5],
    ),
    "sensor": (
        [
            (1, "y", "output", "continuous", "calculated", None, None, "Real"),
            (2, "u", "input", "continuous", None, "0.0", None, "Real"),
            (3, "offset", "parameter", "fixed", "exact", "0.1", None, "Real"),
            (4, "count", "input", "discrete", None, "0", None, "Integer"),
        ],
        {1: "2"},
        [],
    ),
}


def block2(model, identifier, guid, kind="ModelExchange", deps=True):
    """FMI 2.0 description of a block model; deps=False leaves out the outputs' dependencies."""
    variables, outputs, derivatives = BLOCKS[model]
    rows = []
    for vr, name, causality, variability, initial, start, der, typ in variables:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        t = f"<{typ}"
        if start is not None:
            t += f' start="{start}"'
        if der is not None:
            t += f' derivative="{der}"'
        rows.append(f"    <ScalarVariable {attrs}>{t}/></ScalarVariable>")
    out = "".join(
        f'<Unknown index="{i}"' + (f' dependencies="{d}"' if deps else "") + "/>" for i, d in outputs.items()
    )
    ders = "".join(f'<Unknown index="{i}"/>' for i in derivatives)
    ders = f"\n    <Derivatives>{ders}</Derivatives>" if ders else ""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{guid}"
    generationTool="cosync scripts/build-test-fmus.sh" numberOfEventIndicators="0">
  <{kind} modelIdentifier="{identifier}"{cs_attrs(kind)}{me2_attrs(kind, False)}/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>{out}</Outputs>{ders}
  </ModelStructure>
</fmiModelDescription>
"""


def block3(model, identifier, token, kind="ModelExchange"):
    """FMI 3.0 description of a block model."""
    variables, outputs, derivatives = BLOCKS[model]
    rows = ['    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>']
    for vr, name, causality, variability, initial, start, der, typ in variables:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        if start is not None:
            attrs += f' start="{start}"'
        if der is not None:
            attrs += f' derivative="{der}"'
        rows.append(f'    <{"Float64" if typ == "Real" else "Int32"} {attrs}/>')
    structure = [f'    <Output valueReference="{vr}" dependencies="{d}"/>' for vr, d in outputs.items()] + [
        f'    <ContinuousStateDerivative valueReference="{vr}"/>' for vr in derivatives
    ]
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{model}" instantiationToken="{token}"
    generationTool="cosync scripts/build-test-fmus.sh">
  <{kind} modelIdentifier="{identifier}"{cs_attrs(kind)}{me3_attrs(kind, False)}/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
{chr(10).join(structure)}
  </ModelStructure>
</fmiModelDescription>
"""


def blocks(out, so):
    for model in BLOCKS:
        for suffix, kind, v3 in [
            ("2", "ModelExchange", False),
            ("3", "ModelExchange", True),
            ("2cs", "CoSimulation", False),
            ("3cs", "CoSimulation", True),
        ]:
            name = model + suffix
            if not os.path.exists(so(name)):
                continue
            guid = "{cosync-" + name + "-0001}"
            if v3:
                write(f"{out}/{name}.fmu", block3(model, name, guid, kind), (name, so(name)))
            else:
                write(f"{out}/{name}.fmu", block2(model, name, guid, kind), (name, so(name)), "linux64")
    write(
        f"{out}/lagnodeps2.fmu",
        block2("lag", "lag2", "{cosync-lag2-0001}", deps=False),
        ("lag2", so("lag2")),
        "linux64",
    )


def bomb(path, so, honest):
    """A valid FMU plus resources/zeros.bin: 1 GiB of zeros in about 1 MB of deflate, written
    without holding the GiB (one sync-flushed deflate block of 1 MiB of zeros, repeated: each
    copy starts byte-aligned and decodes alone). With honest=False the headers declare 1 KiB."""
    import struct
    import zlib

    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = c.compress(b"\0" * (1 << 20)) + c.flush(zlib.Z_SYNC_FLUSH)
    copies = 1024
    data = block * copies + b"\x03\x00"  # a final, empty fixed-Huffman block
    size = copies << 20
    crc = 0
    chunk = b"\0" * (1 << 20)
    for _ in range(copies):
        crc = zlib.crc32(chunk, crc)
    declared = size if honest else 1024
    write(path, description2("vdp2", "{cosync-vdp2-0001}"), ("vdp2", so), "linux64")
    # Append the member by hand: zipfile would compress the GiB itself.
    with open(path, "rb") as f:
        archive = f.read()
    end = archive.rfind(b"PK\x05\x06")
    count, cd_size, cd_offset = struct.unpack("<HII", archive[end + 10 : end + 20])
    name = b"resources/zeros.bin"
    local = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0, crc, len(data), declared, len(name), 0) + name
    offset = cd_offset
    central = struct.pack(
        "<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0, crc, len(data), declared, len(name), 0, 0, 0, 0, 0, offset
    ) + name
    body = archive[:cd_offset] + local + data
    directory = archive[cd_offset : cd_offset + cd_size] + central
    eocd = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, count + 1, count + 1, len(directory), len(body), 0)
    with open(path, "wb") as f:
        f.write(body + directory + eocd)


main()
