//! JSON Schemas (2020-12, as OpenAPI 3.1 embeds them) of the scenario document, derived from the
//! document types serde reads and from the one table of bounds ([`super::bounds`]): the same
//! source the parser checks against, so the schema cannot promise what the parser refuses.
//!
//! `vehicle` and `road` are dispatched by hand (docs/physics.md §2, §3), so their `oneOf`s are
//! assembled here from each variant's document type, the `kind` key added where it picks the
//! variant. Every numeric field carries its range, unit and default from the bounds table.

use super::bounds::{Bound, Lower, COUNTS, PROFILE_ENVELOPE_LENGTH, TABLE};
use super::{road, traffic, vehicle, ScenarioDoc};
use serde_json::{json, Map, Value};
use utoipa::ToSchema;

/// Which scenario document a schema describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioKind {
    /// A simulation's (`POST /v1/simulations`, `vbi-worker simulate`): `speed` required.
    Simulation,
    /// A sensitivity study's `model.scenario`: no `speed` (it is an input).
    Study,
    /// A speed study's `model.scenario`: no `speed`, no `bridge.flexural_rigidity` (both are
    /// set by the grid).
    SpeedSweep,
}

impl ScenarioKind {
    /// The component name of the schema in the OpenAPI document.
    pub fn schema_name(self) -> &'static str {
        match self {
            ScenarioKind::Simulation => "SimulationScenario",
            ScenarioKind::Study => "StudyScenario",
            ScenarioKind::SpeedSweep => "SweepScenario",
        }
    }

    /// Every kind, for documents that register all three.
    pub const ALL: [ScenarioKind; 3] = [
        ScenarioKind::Simulation,
        ScenarioKind::Study,
        ScenarioKind::SpeedSweep,
    ];
}

/// A reference to the study scenario's component, for `#[schema(schema_with)]`.
pub fn study_ref() -> utoipa::openapi::Ref {
    utoipa::openapi::Ref::from_schema_name(ScenarioKind::Study.schema_name())
}

/// A reference to the speed study scenario's component, for `#[schema(schema_with)]`.
pub fn sweep_ref() -> utoipa::openapi::Ref {
    utoipa::openapi::Ref::from_schema_name(ScenarioKind::SpeedSweep.schema_name())
}

/// The self-contained (no `$ref`) JSON Schema of a scenario document of `kind`.
pub fn json_schema(kind: ScenarioKind) -> Value {
    let mut doc = inlined::<ScenarioDoc>();
    let props = properties(&mut doc);
    props.insert("vehicle".into(), vehicle_schema());
    props.insert("road".into(), road_schema());
    props.insert("traffic".into(), traffic_schema());
    match kind {
        ScenarioKind::Simulation => required(&mut doc).push(json!("speed")),
        ScenarioKind::Study | ScenarioKind::SpeedSweep => {
            properties(&mut doc).remove("speed");
        }
    }
    if kind == ScenarioKind::SpeedSweep {
        if let Some(bridge) = properties(&mut doc).get_mut("bridge") {
            for branch in branches(bridge) {
                if let Some(p) = branch.get_mut("properties").and_then(Value::as_object_mut) {
                    p.remove("flexural_rigidity");
                }
            }
        }
    }
    annotate(&mut doc, "");
    let description = match kind {
        ScenarioKind::Simulation => {
            "A simulation's scenario: bridge, vehicle, road, speed, approach and solver \
             (docs/physics.md); every member but speed has a default."
        }
        ScenarioKind::Study => {
            "A sensitivity study's scenario: as a simulation's, without speed (an input drawn \
             from model.speed); its road must be random and temporal."
        }
        ScenarioKind::SpeedSweep => {
            "A speed study's scenario: as a simulation's, without speed and without \
             bridge.flexural_rigidity (both set by the grid)."
        }
    };
    for (member, text) in [
        (
            "bridge",
            "The bridge (docs/physics.md §1): the Pirton Lane bridge when absent",
        ),
        (
            "solver",
            "Integration scheme and time step (docs/physics.md §4)",
        ),
    ] {
        if let Some(schema) = properties(&mut doc).get_mut(member) {
            schema["description"] = json!(text);
            for branch in branches(schema) {
                if let Some(obj) = branch.as_object_mut() {
                    obj.remove("description");
                }
            }
        }
    }
    doc["title"] = json!(kind.schema_name());
    doc["description"] = json!(description);
    doc
}

/// `vehicle`: absent or null (the `paper_table2` truck), a preset, or a kind with parameters.
fn vehicle_schema() -> Value {
    let kinds = [
        ("moving_forces", inlined::<vehicle::MovingForcesDoc>()),
        ("sprung_mass", inlined::<vehicle::SprungMassDoc>()),
        ("quarter_car", inlined::<vehicle::QuarterCarDoc>()),
        (
            "tractor_semitrailer",
            inlined::<vehicle::TractorSemitrailerDoc>(),
        ),
    ];
    let mut variants = vec![
        json!({"type": "null", "description": "the paper_table2 truck"}),
        inlined::<vehicle::PresetDoc>(),
    ];
    for (kind, mut schema) in kinds {
        properties(&mut schema).insert("kind".into(), json!({"type": "string", "const": kind}));
        required(&mut schema).push(json!("kind"));
        variants.push(schema);
    }
    json!({"description": "The vehicle (docs/physics.md §2): null or absent for the \
                           paper_table2 truck, {\"preset\": ...}, or {\"kind\": ..., parameters}",
           "oneOf": variants})
}

/// `traffic`: several vehicles, each a `vehicle` with its approach, direction and speed rule.
fn traffic_schema() -> Value {
    let mut item = inlined::<traffic::TrafficDoc>();
    properties(&mut item).insert("vehicle".into(), vehicle_schema());
    json!({"description": "Several vehicles (docs/physics.md §9), instead of vehicle and \
                           approach: each its vehicle, approach before the abutment it enters \
                           at, direction and speed rule",
           "type": "array", "items": item})
}

/// `road`: absent or null (smooth), a random road (a class or `gd_n0`), or a measured profile.
fn road_schema() -> Value {
    let mut random = inlined::<road::RandomDoc>();
    random["oneOf"] = json!([{"required": ["class"]}, {"required": ["gd_n0"]}]);
    random["description"] = json!("A random road from an ISO 8608 PSD: its class or gd_n0");
    let mut measured = inlined::<road::ProfileDoc>();
    // The measured road's window has a default of its own; `annotate` keeps a bound once written.
    write_bound(
        &mut properties(&mut measured)["envelope_length"],
        &PROFILE_ENVELOPE_LENGTH,
    );
    measured["description"] = json!("A measured profile: heights r (m) at positions x (m)");
    let mut events = inlined::<road::EventsDoc>();
    events["description"] = json!("A level road with steps, ramps and bumps only");
    json!({"description": "The road surface (docs/physics.md §3), with optional events",
           "oneOf": [{"type": "null", "description": "a smooth road"}, random, measured, events]})
}

/// `T`'s schema as JSON with every `$ref` to the types it uses replaced by their schema.
fn inlined<T: ToSchema>() -> Value {
    let mut named = Vec::new();
    T::schemas(&mut named);
    let defs: Map<String, Value> = named
        .into_iter()
        .map(|(name, schema)| (name, to_json(&schema)))
        .collect();
    let mut schema = to_json(&T::schema());
    inline_refs(&mut schema, &defs);
    schema
}

fn to_json<S: serde::Serialize>(schema: &S) -> Value {
    serde_json::to_value(schema).unwrap_or(Value::Null)
}

/// Replaces every `{"$ref": "#/components/schemas/X"}` in `value` by `defs[X]`, recursively.
fn inline_refs(value: &mut Value, defs: &Map<String, Value>) {
    match value {
        Value::Object(obj) => {
            let target = obj
                .get("$ref")
                .and_then(Value::as_str)
                .and_then(|r| r.strip_prefix("#/components/schemas/"))
                .and_then(|name| defs.get(name));
            if let Some(def) = target {
                *value = def.clone();
                inline_refs(value, defs);
            } else {
                obj.values_mut().for_each(|v| inline_refs(v, defs));
            }
        }
        Value::Array(items) => items.iter_mut().for_each(|v| inline_refs(v, defs)),
        _ => {}
    }
}

fn properties(schema: &mut Value) -> &mut Map<String, Value> {
    if !schema["properties"].is_object() {
        schema["properties"] = json!({});
    }
    schema["properties"].as_object_mut().expect("set above")
}

fn required(schema: &mut Value) -> &mut Vec<Value> {
    if !schema["required"].is_array() {
        schema["required"] = json!([]);
    }
    schema["required"].as_array_mut().expect("set above")
}

/// The schema itself and each of its `oneOf` branches.
fn branches(schema: &mut Value) -> Vec<&mut Value> {
    if schema.get("oneOf").is_some() {
        match schema.get_mut("oneOf") {
            Some(Value::Array(items)) => items.iter_mut().collect(),
            _ => Vec::new(),
        }
    } else {
        vec![schema]
    }
}

/// Writes each numeric field's range, unit and default from the bounds table onto the schema,
/// walking it with the field's path (`bridge.span`; vehicle parameters by name, as the parser
/// checks them against the bound of their kind: `tyre_stiffness` against `stiffness`).
fn annotate(schema: &mut Value, path: &str) {
    if let Some(Value::Array(items)) = schema.get_mut("oneOf") {
        items.iter_mut().for_each(|s| annotate(s, path));
    }
    if let Some(items) = schema.get_mut("items") {
        annotate(items, path);
        if let Some(count) = COUNTS.iter().find(|c| c.field == path) {
            schema["minItems"] = json!(count.min);
            schema["maxItems"] = json!(count.max);
        }
    }
    if let Some(Value::Object(props)) = schema.get_mut("properties") {
        for (name, prop) in props.iter_mut() {
            let child = crate::validation::join_path(path, name);
            annotate(prop, &child);
        }
    }
    let kind = type_names(schema);
    if schema.get("maximum").is_some() {
        // Bounded already (a variant's own bound).
    } else if kind.contains(&"number") {
        if let Some(bound) = bound_of(path) {
            write_bound(schema, bound);
        }
    } else if kind.contains(&"integer") {
        if let Some(count) = COUNTS.iter().find(|c| c.field == path) {
            schema["minimum"] = json!(count.min);
            schema["maximum"] = json!(count.max);
            schema["default"] = json!(count.default);
            schema["description"] =
                json!(format!("{}: [{}, {}]", count.field, count.min, count.max));
        }
    }
}

fn type_names(schema: &Value) -> Vec<&str> {
    match schema.get("type") {
        Some(Value::String(t)) => vec![t.as_str()],
        Some(Value::Array(ts)) => ts.iter().filter_map(Value::as_str).collect(),
        _ => Vec::new(),
    }
}

/// The bound of the field at `path`: by its path, or under `vehicle` by the name of the
/// parameter's kind (its last `_`-separated words).
fn bound_of(path: &str) -> Option<&'static Bound> {
    if let Some(b) = TABLE.iter().find(|b| b.field == path) {
        return Some(b);
    }
    // A traffic vehicle's members are bounded as the scenario's own (its fixed speed as speed).
    if let Some(rest) = path.strip_prefix("traffic.") {
        return bound_of(if rest == "speed.m_s" { "speed" } else { rest });
    }
    let name = path.strip_prefix("vehicle.")?.rsplit('.').next()?;
    TABLE.iter().find(|b| {
        !b.field.contains('.') && (name == b.field || name.ends_with(&format!("_{}", b.field)))
    })
}

fn write_bound(schema: &mut Value, bound: &Bound) {
    match bound.lower {
        Lower::Closed => schema["minimum"] = json!(bound.min),
        Lower::Open => schema["exclusiveMinimum"] = json!(bound.min),
    }
    schema["maximum"] = json!(bound.max);
    if let Some(default) = bound.default {
        schema["default"] = json!(default);
    }
    let unit = if bound.unit.is_empty() {
        String::new()
    } else {
        format!(" ({})", bound.unit)
    };
    schema["description"] = json!(format!("{}{unit}: {}", bound.field, bound.range_text()));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schema of member `name` of `schema`, through the `oneOf` of an optional member.
    fn member<'a>(schema: &'a Value, name: &str) -> &'a Value {
        let s = &schema["properties"][name];
        match s["oneOf"].as_array() {
            Some(branches) => branches
                .iter()
                .find(|b| b.get("properties").is_some())
                .unwrap_or(s),
            None => s,
        }
    }

    #[test]
    fn simulation_schema_requires_speed_and_carries_the_bounds() {
        let s = json_schema(ScenarioKind::Simulation);
        assert!(s["required"].as_array().unwrap().contains(&json!("speed")));
        let span = &member(&s, "bridge")["properties"]["span"];
        assert_eq!(span["minimum"], json!(1.0));
        assert_eq!(span["maximum"], json!(500.0));
        assert_eq!(span["default"], json!(40.0));
        assert_eq!(s["properties"]["speed"]["exclusiveMinimum"], json!(0.0));
        assert_eq!(s["properties"]["speed"]["maximum"], json!(150.0));
        let modes = &member(&s, "bridge")["properties"]["modes"];
        assert_eq!(
            (modes["minimum"].clone(), modes["maximum"].clone()),
            (json!(1), json!(200))
        );
        assert!(
            !s.to_string().contains("$ref"),
            "the schema is self-contained"
        );
    }

    #[test]
    fn study_schemas_leave_out_what_the_study_sets() {
        let study = json_schema(ScenarioKind::Study);
        assert!(study["properties"].get("speed").is_none());
        assert_eq!(study["additionalProperties"], json!(false));
        let sweep = json_schema(ScenarioKind::SpeedSweep);
        assert!(member(&sweep, "bridge")["properties"]
            .get("flexural_rigidity")
            .is_none());
        assert!(member(&study, "bridge")["properties"]
            .get("flexural_rigidity")
            .is_some());
        assert!(member(&sweep, "bridge")["properties"].get("span").is_some());
    }

    #[test]
    fn vehicle_kinds_are_tagged_and_their_parameters_bounded() {
        let s = json_schema(ScenarioKind::Simulation);
        let variants = s["properties"]["vehicle"]["oneOf"].as_array().unwrap();
        let quarter = variants
            .iter()
            .find(|v| v["properties"]["kind"]["const"] == "quarter_car")
            .expect("quarter_car variant");
        assert!(quarter["required"]
            .as_array()
            .unwrap()
            .contains(&json!("kind")));
        let tyre = &quarter["properties"]["tyre_stiffness"];
        assert_eq!(tyre["exclusiveMinimum"], json!(0.0));
        assert_eq!(tyre["maximum"], json!(1e10));
        let truck = variants
            .iter()
            .find(|v| v["properties"]["kind"]["const"] == "tractor_semitrailer")
            .unwrap();
        assert_eq!(
            truck["properties"]["axle_masses"]["items"]["maximum"],
            json!(1e5)
        );
    }
}
