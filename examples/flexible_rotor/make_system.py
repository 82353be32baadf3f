"""Writes the flexible-rotor system for libcosim in both formats, from one list of
connections: OspSystemStructure.xml (OSP) and ssp/SystemStructure.ssd
(SSP 1.0, in the folder ssp/). The rotor (4 beam elements, a disk) sits on two sabb_element bearings, A and
B, and a drivetrain gives their shaft speed. Run it after changing the connections:
python examples/flexible_rotor/make_system.py."""

from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
AXES = "xyz"
STEP = 1e-4
SIMULATORS = {  # name: FMU, relative to this folder
    "drivetrain": "../../target/partners/drivetrain.fmu",
    "rotor": "../../target/partners/flexible_rotor.fmu",
    "bearing_A": "../../target/fmu/sabb_element.fmu",
    "bearing_B": "../../target/fmu/sabb_element.fmu",
}
# Journal motion to each bearing, the force and its Jacobian back, the speed to both.
INITIAL = {"rotor": {"lin_point": ("Integer", 1)}}


def connections():
    out = []
    for j in "AB":
        bearing = f"bearing_{j}"
        out.append(("drivetrain", "omega_s", bearing, "omega_s"))
        for a in AXES:
            out.append(("rotor", f"delta_{j}_{a}", bearing, f"delta_{a}"))
            out.append(("rotor", f"v_{j}_{a}", bearing, f"v_{a}"))
            out.append((bearing, f"Ft_{a}", "rotor", f"Ft_{j}_{a}"))
            out.append((bearing, f"ct_{a}{a}", "rotor", f"ct_{j}_{a}{a}"))
            for b in AXES:
                out.append((bearing, f"kt_{a}{b}", "rotor", f"kt_{j}_{a}{b}"))
    return out


def osp() -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">',
             f"  <BaseStepSize>{STEP}</BaseStepSize>", "  <Algorithm>fixedStep</Algorithm>", "  <Simulators>"]
    for name, source in SIMULATORS.items():
        lines.append(f"    <Simulator name={quoteattr(name)} source={quoteattr(source)}>")
        if name in INITIAL:
            lines.append("      <InitialValues>")
            for var, (kind, value) in INITIAL[name].items():
                lines.append(f'        <InitialValue variable="{var}"><{kind} value="{value}"/></InitialValue>')
            lines.append("      </InitialValues>")
        lines.append("    </Simulator>")
    lines += ["  </Simulators>", "  <Connections>"]
    for src, out, dst, inp in connections():
        lines += ["    <VariableConnection>", f'      <Variable simulator="{src}" name="{out}"/>',
                  f'      <Variable simulator="{dst}" name="{inp}"/>', "    </VariableConnection>"]
    lines += ["  </Connections>", "</OspSystemStructure>", ""]
    return "\n".join(lines)


def ssd() -> str:
    inputs, outputs = {}, {}
    for src, out, dst, inp in connections():
        outputs.setdefault(src, []).append(out)
        inputs.setdefault(dst, []).append(inp)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
             ' xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
             ' xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
             ' xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
             ' name="flexible_rotor" version="1.0">',
             '  <ssd:System name="flexible_rotor">', "    <ssd:Elements>"]
    for name, source in SIMULATORS.items():
        lines.append(f'      <ssd:Component name="{name}" source="../{source}">')
        lines.append("        <ssd:Connectors>")
        for var in dict.fromkeys(inputs.get(name, [])):
            lines.append(f'          <ssd:Connector name="{var}" kind="input"><ssc:Real/></ssd:Connector>')
        for var in dict.fromkeys(outputs.get(name, [])):
            lines.append(f'          <ssd:Connector name="{var}" kind="output"><ssc:Real/></ssd:Connector>')
        lines.append("        </ssd:Connectors>")
        if name in INITIAL:
            lines += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                      "            <ssd:ParameterValues>", '              <ssv:ParameterSet version="1.0" name="initial">',
                      "                <ssv:Parameters>"]
            for var, (kind, value) in INITIAL[name].items():
                lines.append(f'                  <ssv:Parameter name="{var}"><ssv:{kind} value="{value}"/></ssv:Parameter>')
            lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                      "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>", "        </ssd:ParameterBindings>"]
        lines.append("      </ssd:Component>")
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for src, out, dst, inp in connections():
        lines.append(f'      <ssd:Connection startElement="{src}" startConnector="{out}" endElement="{dst}" endConnector="{inp}"/>')
    lines += ["    </ssd:Connections>", "  </ssd:System>", "  <ssd:DefaultExperiment>",
              f'    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{STEP}"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>',
              "  </ssd:DefaultExperiment>", "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    (HERE / "OspSystemStructure.xml").write_text(osp())
    (HERE / "ssp").mkdir(exist_ok=True)
    (HERE / "ssp" / "SystemStructure.ssd").write_text(ssd())
    print("wrote", HERE / "OspSystemStructure.xml", "and", HERE / "ssp/SystemStructure.ssd")
