//! What the variables' descriptions and the documentation's tables say agrees with the
//! variable tables (modelDescription/*.toml) and with what the FMUs do:
//! - each table in README.md and docs/model.md marked `<!-- variables: <fmu> … -->` names
//!   every input, output and calculated parameter of that FMU, with its causality, and
//!   every phrase in parentheses after names is in each named variable's description;
//! - every force description says which body exerts it on which, and a run of the packaged
//!   FMU shows that sign;
//! - the force and stiffness descriptions are one sentence that a tooltip can show.

mod abi;

use abi::*;
use sabb::fmi::variables::{self, element, Causality, VariableInfo};

/// The two FMUs: the identifier used in the docs' markers, the generated table, and the
/// description of each variable from the same table.
struct Table {
    identifier: &'static str,
    variables: &'static [VariableInfo],
    descriptions: Vec<(String, String)>,
}

fn tables() -> [Table; 2] {
    [
        Table {
            identifier: "sabb",
            variables: variables::VARIABLES,
            descriptions: descriptions(variables::MODEL_DESCRIPTION),
        },
        Table {
            identifier: "sabb_element",
            variables: element::VARIABLES,
            descriptions: descriptions(element::MODEL_DESCRIPTION),
        },
    ]
}

/// (name, description) of every ScalarVariable of a model description.
fn descriptions(md: &str) -> Vec<(String, String)> {
    let mut reader = quick_xml::Reader::from_str(md);
    let mut out = Vec::new();
    loop {
        match reader.read_event().unwrap() {
            quick_xml::events::Event::Eof => break,
            quick_xml::events::Event::Start(e) if e.name().as_ref() == b"ScalarVariable" => {
                let attr = |key: &str| {
                    e.attributes()
                        .map(|a| a.unwrap())
                        .find(|a| a.key.as_ref() == key.as_bytes())
                        .map(|a| a.unescape_value().unwrap().into_owned())
                        .unwrap_or_default()
                };
                out.push((attr("name"), attr("description")));
            }
            _ => {}
        }
    }
    out
}

impl Table {
    fn description(&self, name: &str) -> &str {
        &self.descriptions.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{name}: no description")).1
    }

    fn variable(&self, name: &str) -> Option<&'static VariableInfo> {
        self.variables.iter().find(|v| v.name == name)
    }
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Local => "local",
    }
}

/// One row of a documentation table: its causality, and its names each with the phrases
/// in parentheses that follow them (`a`, `b` (p, q) gives a and b the phrases p and q);
/// `a` … `b` names every variable from a to b in the table's order.
struct Row {
    causality: String,
    names: Vec<(String, Vec<String>)>,
}

fn parse_row(line: &str, table: &Table) -> Row {
    let cells: Vec<&str> = line.trim().trim_matches('|').split('|').map(str::trim).collect();
    let (causality, text) = (cells[0].to_string(), cells[1]);
    let (mut names, mut pending): (Vec<(String, Vec<String>)>, Vec<String>) = (Vec::new(), Vec::new());
    let mut range = false;
    let mut chars = text.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        match c {
            '`' => {
                let end = text[i + 1..].find('`').expect("a closing backtick") + i + 1;
                let name = text[i + 1..end].to_string();
                if range {
                    let position = |n: &str| table.variables.iter().position(|v| v.name == n);
                    let first = pending.last().and_then(|n| position(n)).expect("a range starts at a variable");
                    let last = position(&name).unwrap_or_else(|| panic!("a range ends at a variable, not {name}"));
                    pending.extend(table.variables[first + 1..last].iter().map(|v| v.name.to_string()));
                    range = false;
                }
                pending.push(name);
                while chars.peek().is_some_and(|&(j, _)| j <= end) {
                    chars.next();
                }
            }
            '…' => range = true,
            '(' => {
                let mut depth = 1;
                let start = i + 1;
                let mut end = start;
                for (j, d) in chars.by_ref() {
                    depth += match d {
                        '(' => 1,
                        ')' => -1,
                        _ => 0,
                    };
                    if depth == 0 {
                        end = j;
                        break;
                    }
                }
                let phrases: Vec<String> = text[start..end].split(", ").map(str::to_string).collect();
                names.extend(pending.drain(..).map(|n| (n, phrases.clone())));
            }
            _ => {}
        }
    }
    names.extend(pending.drain(..).map(|n| (n, Vec::new())));
    Row { causality, names }
}

/// The rows of the table after each marker `<!-- variables: <identifier> …` in `text`.
fn marked_tables<'a>(text: &'a str, identifier: &str) -> Vec<Vec<&'a str>> {
    let marker = format!("<!-- variables: {identifier} ");
    let mut tables = Vec::new();
    for (at, _) in text.match_indices(&marker) {
        let lines = text[at..].lines().skip(1).take_while(|l| l.starts_with('|'));
        // The header and the separator.
        tables.push(lines.skip(2).collect());
    }
    tables
}

#[test]
fn the_docs_variable_tables_name_every_variable_as_its_table_describes_it() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for file in ["README.md", "docs/model.md"] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        for table in tables() {
            let found = marked_tables(&text, table.identifier);
            assert_eq!(found.len(), 1, "{file}: one table of {}", table.identifier);
            let mut named = Vec::new();
            for line in &found[0] {
                let row = parse_row(line, &table);
                for (name, phrases) in &row.names {
                    let Some(v) = table.variable(name) else {
                        // A parameter row may speak of what is not there (`M` of the element).
                        assert_eq!(
                            row.causality, "parameter",
                            "{file}: {name} is not a variable of {}",
                            table.identifier
                        );
                        continue;
                    };
                    assert_eq!(causality_name(v.causality), row.causality, "{file}: {name} in {}", table.identifier);
                    let description = table.description(name).to_lowercase();
                    for phrase in phrases.iter().filter(|_| row.causality != "parameter") {
                        assert!(
                            description.contains(&phrase.to_lowercase()),
                            "{file}: the table says {name} is \"{phrase}\", its description \"{description}\" does not"
                        );
                    }
                    named.push(name.clone());
                }
            }
            for v in table.variables.iter().filter(|v| v.causality != Causality::Parameter) {
                assert!(
                    named.iter().any(|n| n == v.name),
                    "{file}: the table of {} lacks {}",
                    table.identifier,
                    v.name
                );
            }
        }
    }
}

/// The direction a description states for a force or load along an axis, as the sign of
/// the value when the shaft (the journal) is pushed along that axis: +1 for a force of the
/// shaft on the bearing (or a load on the shaft, which moves it that way), −1 for a force
/// of the bearing on the shaft; None when it says neither, or both.
fn stated_direction(description: &str) -> Option<f64> {
    let d = description.to_lowercase();
    let along = ["shaft on the bearing", "journal on the bearing", "journal puts on the bearing", "load on the shaft"];
    let against = ["on the shaft", "on the journal"]
        .iter()
        .flat_map(|to| ["balls", "bearing", "housing", "race"].into_iter().map(move |from| format!("{from} {to}")));
    let plus = along.iter().any(|p| d.contains(p));
    let minus = against.into_iter().any(|p| d.contains(&p));
    match (plus, minus) {
        (true, false) => Some(1.0),
        (false, true) => Some(-1.0),
        _ => None,
    }
}

/// Every force and load along an axis (unit N, a name ending in _x, _y or _z).
fn forces(table: &Table) -> impl Iterator<Item = &'static VariableInfo> + '_ {
    table.variables.iter().filter(|v| v.unit == "N" && ["_x", "_y", "_z"].iter().any(|s| v.name.ends_with(s)))
}

#[test]
fn every_force_description_states_its_direction() {
    for table in tables() {
        for v in forces(&table) {
            let description = table.description(v.name);
            assert!(
                stated_direction(description).is_some(),
                "{}: the description of {} (\"{description}\") does not say which body exerts it on which",
                table.identifier,
                v.name
            );
        }
    }
}

fn value(f: &Fmu, name: &str) -> f64 {
    let (status, x) = f.get(&[name]);
    assert_eq!(status, OK, "{}", f.last_message());
    x[0]
}

/// The signs a run shows, per force variable of sabb.fmu, when the shaft is pushed along
/// each axis: the force outputs at rest under a load along +k, the change of δ_k that
/// the load input F_k makes, and the damping part Ft_k − Fb_k while the shaft moves.
fn sabb_signs() -> Vec<(String, f64)> {
    let mut signs = Vec::new();
    for axis in ["x", "y", "z"] {
        let f = Fmu::new("signs");
        let load = format!("F_{axis}");
        assert_eq!(f.set(&[("g", 0.0), (&load, 1000.0)]), OK);
        f.initialize();
        // Pushed along +k by the load: it moves along +k, and the forces are what it does.
        signs.push((load.clone(), value(&f, &format!("delta_{axis}"))));
        for force in ["Fb", "Ft"] {
            signs.push((format!("{force}_{axis}"), value(&f, &format!("{force}_{axis}"))));
        }
        // More load after the first step (before it, a new load moves the start instead):
        // the shaft moves on along +k, and the damping's force is Ft − Fb.
        assert_eq!(f.step(0.0, 1e-5), OK);
        assert_eq!(f.set(&[(&load, 3000.0)]), OK);
        assert_eq!(f.step(1e-5, 2e-5), OK);
        let moving = value(&f, &format!("v_{axis}"));
        assert!(moving > 0.0, "v_{axis} = {moving} after a load step along +{axis}");
        let damping = value(&f, &format!("Ft_{axis}")) - value(&f, &format!("Fb_{axis}"));
        signs.push((format!("Ft_{axis} (damping)"), damping));
    }
    signs
}

/// The same for sabb_element.fmu: the journal displaced along +k, moving along +k, and
/// the static load along +k with the displacement that carries it.
fn element_signs() -> Vec<(String, f64)> {
    let mut signs = Vec::new();
    for axis in ["x", "y", "z"] {
        let f = Fmu::element("signs");
        assert_eq!(f.set(&[(&format!("F_static_{axis}"), 1000.0)]), OK);
        f.initialize();
        signs.push((format!("F_static_{axis}"), value(&f, &format!("delta_static_{axis}"))));
        assert_eq!(f.set(&[(&format!("delta_{axis}"), 10e-6)]), OK);
        for force in ["Fb", "Ft"] {
            signs.push((format!("{force}_{axis}"), value(&f, &format!("{force}_{axis}"))));
        }
        assert_eq!(f.set(&[(&format!("v_{axis}"), 1e-3)]), OK);
        let damping = value(&f, &format!("Ft_{axis}")) - value(&f, &format!("Fb_{axis}"));
        signs.push((format!("Ft_{axis} (damping)"), damping));
    }
    signs
}

#[test]
fn the_sign_each_force_description_states_is_the_sign_a_run_shows() {
    for (table, signs) in tables().into_iter().zip([sabb_signs(), element_signs()]) {
        for v in forces(&table) {
            let description = table.description(v.name);
            let stated = stated_direction(description).expect("every_force_description_states_its_direction");
            let observed: Vec<&(String, f64)> =
                signs.iter().filter(|(n, _)| n == v.name || n.starts_with(&format!("{} (", v.name))).collect();
            assert!(!observed.is_empty(), "{}: no run observes {}", table.identifier, v.name);
            for (what, x) in observed {
                assert!(
                    x.abs() > 0.0 && x.signum() == stated,
                    "{}: {what} = {x} when the shaft is pushed along +axis, but its description says \"{description}\"",
                    table.identifier
                );
            }
        }
    }
}

#[test]
fn force_and_stiffness_descriptions_are_one_sentence_for_a_tooltip() {
    for table in tables() {
        for v in table.variables.iter().filter(|v| ["Fb_", "Ft_", "kt_", "ct_"].iter().any(|p| v.name.starts_with(p))) {
            let d = table.description(v.name);
            let sentences = d.split(". ").skip(1).filter(|s| s.starts_with(char::is_uppercase)).count();
            assert!(
                sentences == 0 && !d.ends_with('.'),
                "{}: {} has more than one sentence: {d}",
                table.identifier,
                v.name
            );
            assert!(
                d.len() <= 200,
                "{}: {} has {} characters, more than a tooltip shows: {d}",
                table.identifier,
                v.name,
                d.len()
            );
        }
    }
}
