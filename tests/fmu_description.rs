//! modelDescription.xml, the value-reference table and the code agree.

use quick_xml::events::Event;
use quick_xml::Reader;
use sabb::fmi::core::Status;
use sabb::fmi::sabb::Instance;
use sabb::fmi::variables::{element, Causality, Kind, VariableInfo, MODEL_DESCRIPTION, VARIABLES};
use sabb::fmi::{Access, FmuInstance};

#[derive(Debug, Default)]
struct XmlVariable {
    name: String,
    vr: u32,
    causality: String,
    variability: String,
    kind: String,
    start: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    has_description: bool,
    unit: Option<String>,
}

/// The variables, unit names, ModelStructure's Outputs and InitialUnknowns (their indices)
/// and the log categories of a model description.
fn parse(md: &str) -> (Vec<XmlVariable>, Vec<String>, [Vec<usize>; 2], Vec<String>) {
    let mut reader = Reader::from_str(md);
    let mut variables = Vec::new();
    let mut units = Vec::new();
    let mut structure = [Vec::new(), Vec::new()];
    let mut categories = Vec::new();
    let mut section = None;
    loop {
        match reader.read_event().unwrap() {
            Event::Eof => break,
            Event::Start(e) | Event::Empty(e) => {
                let attr = |key: &str| {
                    e.attributes()
                        .map(|a| a.unwrap())
                        .find(|a| a.key.as_ref() == key.as_bytes())
                        .map(|a| a.unescape_value().unwrap().into_owned())
                };
                match e.name().as_ref() {
                    b"ScalarVariable" => variables.push(XmlVariable {
                        name: attr("name").unwrap(),
                        vr: attr("valueReference").unwrap().parse().unwrap(),
                        causality: attr("causality").unwrap(),
                        variability: attr("variability").unwrap(),
                        has_description: attr("description").is_some_and(|d| !d.is_empty()),
                        ..Default::default()
                    }),
                    b"Real" | b"Integer" => {
                        let v = variables.last_mut().unwrap();
                        v.kind = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
                        v.start = attr("start").map(|s| s.parse().unwrap());
                        v.min = attr("min").map(|s| s.parse().unwrap());
                        v.max = attr("max").map(|s| s.parse().unwrap());
                        v.unit = attr("unit");
                    }
                    b"Unit" => units.push(attr("name").unwrap()),
                    b"Category" => categories.push(attr("name").unwrap()),
                    b"Outputs" => section = Some(0),
                    b"InitialUnknowns" => section = Some(1),
                    b"Unknown" => {
                        if let Some(k) = section {
                            structure[k].push(attr("index").unwrap().parse().unwrap());
                        }
                    }
                    _ => {}
                }
            }
            Event::End(e) if matches!(e.name().as_ref(), b"Outputs" | b"InitialUnknowns") => section = None,
            _ => {}
        }
    }
    (variables, units, structure, categories)
}

#[test]
fn xml_and_value_reference_table_agree() {
    check_xml(MODEL_DESCRIPTION, VARIABLES);
    check_xml(element::MODEL_DESCRIPTION, element::VARIABLES);
}

fn check_xml(md: &str, table: &[VariableInfo]) {
    let (xml, units, [outputs, initial_unknowns], categories) = parse(md);
    assert_eq!(xml.len(), table.len());
    for (x, v) in xml.iter().zip(table) {
        assert_eq!(x.name, v.name);
        assert_eq!(x.vr, v.vr, "{}", v.name);
        assert_eq!(x.kind, format!("{:?}", v.kind), "{}", v.name);
        let causality = format!("{:?}", v.causality);
        assert_eq!(x.causality, causality[..1].to_lowercase() + &causality[1..], "{}", v.name);
        assert_eq!(x.variability, v.variability, "{}", v.name);
        assert_eq!((x.start, x.min, x.max), (v.start, v.min, v.max), "{}", v.name);
        assert!(x.has_description, "{} has no description", v.name);
        if let Some(u) = &x.unit {
            assert!(units.contains(u), "unit {u} of {} has no UnitDefinition", v.name);
        }
    }
    let indices = |keep: &dyn Fn(Causality) -> bool| -> Vec<usize> {
        table.iter().enumerate().filter(|(_, v)| keep(v.causality)).map(|(i, _)| i + 1).collect()
    };
    assert_eq!(outputs, indices(&|c| c == Causality::Output), "ModelStructure/Outputs: every output by its index");
    // FMI 2.0 §2.2.8: the outputs, the calculated parameters and the state derivatives
    // (der(theta_s), a local; the states are outputs).
    let initial = indices(&|c| matches!(c, Causality::Output | Causality::CalculatedParameter | Causality::Local));
    assert_eq!(initial_unknowns, initial, "ModelStructure/InitialUnknowns");
    for c in ["logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"] {
        assert!(categories.iter().any(|x| x == c), "log category {c}");
    }
    for unit in ["m", "m/s", "m/s2", "N", "N/m", "N/m1.5", "kg", "s", "rad", "rad/s"] {
        assert!(units.iter().any(|u| u == unit), "UnitDefinition for {unit}");
    }
}

#[test]
fn the_contract_names_of_model_md_are_there() {
    let inputs = ["F_x", "F_y", "F_z", "omega_s"];
    let outputs = [
        "delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "a_x", "a_y", "a_z", "Fb_x", "Fb_y", "Fb_z", "k_x",
        "k_y", "k_z", "theta_s", "omega_c",
    ];
    let parameters = [
        "D_b",
        "f_ir",
        "f_or",
        "alpha_0",
        "N_b",
        "M",
        "K",
        "sigma",
        "e",
        "g",
        "P_n",
        "P_irw",
        "N_irw",
        "theta0_irw",
        "P_orw",
        "N_orw",
        "theta0_orw",
        "psi_0",
        "theta0_s",
    ];
    for (names, causality) in
        [(&inputs[..], Causality::Input), (&outputs[..], Causality::Output), (&parameters[..], Causality::Parameter)]
    {
        for name in names {
            let v = VARIABLES.iter().find(|v| v.name == *name).unwrap_or_else(|| panic!("{name} is missing"));
            assert_eq!(v.causality, causality, "{name}");
        }
    }
    for name in ["N_b", "N_irw", "N_orw"] {
        assert_eq!(VARIABLES.iter().find(|v| v.name == name).unwrap().kind, Kind::Integer, "{name}");
    }
}

fn quiet() -> Instance {
    Instance::new("t", Box::new(|_, _, _| {}), false)
}

#[test]
fn every_variable_is_readable_and_starts_at_its_declared_start() {
    let mut fmu = quiet();
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    for v in VARIABLES {
        let value = match v.kind {
            Kind::Real => {
                let mut x = [f64::NAN];
                assert_eq!(fmu.get_real(&[v.vr], &mut x), Status::Ok, "{}", v.name);
                x[0]
            }
            Kind::Integer => {
                let mut x = [i32::MIN];
                assert_eq!(fmu.get_integer(&[v.vr], &mut x), Status::Ok, "{}", v.name);
                x[0] as f64
            }
        };
        assert!(value.is_finite(), "{} = {value}", v.name);
        if let Some(start) = v.start {
            assert_eq!(value, start, "{}: the XML start and the model's default differ", v.name);
        }
    }
}

#[test]
fn declared_ranges_are_the_ranges_the_model_accepts() {
    // What can be set: the inputs and parameters (outputs and locals are computed).
    for v in VARIABLES.iter().filter(|v| !matches!(v.causality, Causality::Output | Causality::Local)) {
        let (Some(min), Some(max)) = (v.min, v.max) else { panic!("{} has no range", v.name) };
        let set = |value: f64| {
            let mut fmu = quiet();
            match v.kind {
                Kind::Real => fmu.set_real(&[v.vr], &[value]),
                Kind::Integer => fmu.set_integer(&[v.vr], &[value as i32]),
            }
        };
        // P_n, P_irw, P_orw are also bounded relative to A; at the default geometry A = 23.7 mm.
        // A spall's depth is also bounded by the ball radius D_b/2, 4.76 mm by default.
        let relative = matches!(v.name, "P_n" | "P_irw" | "P_orw" | "spall_or_depth" | "spall_ir_depth");
        if !relative {
            assert_eq!(set(min), Status::Ok, "{} = min {min}", v.name);
            assert_eq!(set(max), Status::Ok, "{} = max {max}", v.name);
        }
        let step = if v.kind == Kind::Integer { 1.0 } else { 1e-9 * min.abs().max(max.abs()).max(1e-300) };
        assert_eq!(set(max + step.max(max.abs() * 1e-9)), Status::Error, "{} just above max", v.name);
        assert_eq!(set(min - step.max(min.abs() * 1e-9)), Status::Error, "{} just below min", v.name);
        if v.kind == Kind::Real {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert_eq!(set(bad), Status::Error, "{} = {bad}", v.name);
            }
        }
    }
}
