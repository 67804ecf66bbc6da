//! Bad input, Rust side: random JSON documents built from the real keys of the configuration
//! never panic `Config::from_json`; an accepted document round-trips; a rejected one names a key
//! that is in the document (or, for a cross-field rule, a real key of a section it gives), and a
//! stepped batch of any accepted document stays finite.

use proptest::prelude::*;
use serde_json::{Map, Value};
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::Error;

fn defaults() -> Value {
    serde_json::to_value(Config::default()).unwrap()
}

/// Every key path of the defaults (sections and leaves).
fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    if let Value::Object(m) = v {
        for (k, sub) in m {
            prefix.push(k.clone());
            out.push(prefix.clone());
            paths(sub, prefix, out);
            prefix.pop();
        }
    }
}

fn all_paths() -> Vec<Vec<String>> {
    let mut out = Vec::new();
    paths(&defaults(), &mut Vec::new(), &mut out);
    out
}

/// A random JSON value: scalars of every kind (huge, tiny, negative), short arrays, small
/// objects, the key's own default scaled.
fn value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        (-100i64..100).prop_map(Value::from),
        any::<f64>()
            .prop_filter("finite", |f| f.is_finite())
            .prop_map(Value::from),
        (-10.0f64..10.0).prop_map(Value::from),
        "[a-z_/0-9-]{0,8}".prop_map(Value::String),
        prop_oneof![
            Just("line"),
            Just("fixed_time"),
            Just("pd"),
            Just("lock"),
            Just("explicit"),
            Just("5q-4k")
        ]
        .prop_map(|s| Value::String(s.into())),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            proptest::collection::btree_map("[a-z_]{1,6}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect::<Map<_, _>>())),
        ]
    })
}

fn set(doc: &mut Value, path: &[String], v: Value) {
    let mut node = doc;
    for p in &path[..path.len() - 1] {
        if !node.get(p).is_some_and(Value::is_object) {
            node.as_object_mut()
                .unwrap()
                .insert(p.clone(), Value::Object(Map::new()));
        }
        node = node.get_mut(p).unwrap();
    }
    node.as_object_mut()
        .unwrap()
        .insert(path[path.len() - 1].clone(), v);
}

fn resolve<'a>(doc: &'a Value, field: &str) -> Option<&'a Value> {
    let mut node = doc;
    for part in field.split('.') {
        let (key, idx) = match part.split_once('[') {
            Some((k, rest)) => (k, Some(rest)),
            None => (part, None),
        };
        node = node.get(key)?;
        if let Some(rest) = idx {
            for i in rest.split('[') {
                node = node.get(i.trim_end_matches(']').parse::<usize>().ok()?)?;
            }
        }
    }
    Some(node)
}

/// `a.b[2]` -> `a.b` (a cross-field rule may name an element the document does not give).
fn strip_index(field: &str) -> &str {
    let mut f = field;
    while f.ends_with(']') {
        f = &f[..f.rfind('[').unwrap_or(f.len() - 1)];
    }
    f
}

/// Scale a default number by `f` (keeps the kind: integers stay integers).
fn scaled(d: &Value, f: f64) -> Value {
    match d {
        Value::Number(n) if n.is_f64() => Value::from(n.as_f64().unwrap() * f),
        Value::Number(n) => Value::from((n.as_f64().unwrap() * f).round() as i64),
        other => other.clone(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_documents_never_panic_and_errors_name_a_key(
        picks in proptest::collection::vec((any::<prop::sample::Index>(), value(), 0u8..4, -3.0f64..3.0), 1..6)
    ) {
        let ps = all_paths();
        let defs = defaults();
        let mut doc = Value::Object(Map::new());
        for (idx, v, how, f) in picks {
            let path = idx.get(&ps);
            let dotted = path.join(".");
            let d = resolve(&defs, &dotted).unwrap();
            // half the values are the default scaled (mostly valid), half anything at all
            let v = if how < 2 { scaled(d, 10f64.powf(f)) } else { v };
            set(&mut doc, path, v);
        }
        let text = doc.to_string();
        let res = std::panic::catch_unwind(|| Config::from_json(&text));
        prop_assert!(res.is_ok(), "panic on {}", text);
        match res.unwrap() {
            Ok(cfg) => {
                prop_assert_eq!(Config::from_json(&cfg.to_json()).unwrap(), cfg.clone());
                // an accepted scenario steps without NaN (a diverged robot keeps its last
                // finite state)
                let mut b = Batch::new(cfg, 1, 0, Some(1)).unwrap();
                b.step(20);
                let r = &b.robots()[0];
                let z = r.estimates();
                let (z1, z2, z3) = (z.zhat_1, z.zhat_2, z.zhat_3);
                for x in r.state().iter().chain(r.torques()).chain(z1).chain(z2).chain(z3) {
                    prop_assert!(x.is_finite(), "non-finite state after 20 steps of {}", text);
                }
            }
            Err(e) => {
                let (field, kind) = match &e {
                    Error::Config { field, .. } => (field.clone(), "config"),
                    Error::Type { field, .. } => (field.clone(), "type"),
                    Error::Invalid(m) => (m.clone(), "invalid"),
                };
                prop_assert!(kind != "invalid", "{}: {}", text, e);
                let top = field.split(['.', '[']).next().unwrap();
                prop_assert!(doc.get(top).is_some(), "{} names {} not in {}", e, field, text);
                let known = resolve(&doc, &field).is_some()
                    || resolve(&defs, strip_index(&field)).is_some();
                prop_assert!(known, "{} names {}, in neither {} nor the defaults", e, field, text);
                prop_assert!(e.to_string().len() > field.len() + 2, "{}", e);
            }
        }
    }

    #[test]
    fn a_section_given_as_anything_but_a_table_is_a_type_error(
        idx in any::<prop::sample::Index>(),
        v in value().prop_filter("not an object", |v| !v.is_object()),
    ) {
        let sections: Vec<Vec<String>> = all_paths()
            .into_iter()
            .filter(|p| resolve(&defaults(), &p.join(".")).is_some_and(Value::is_object))
            .collect();
        let path = idx.get(&sections);
        let mut doc = Value::Object(Map::new());
        set(&mut doc, path, v);
        let e = Config::from_json(&doc.to_string()).unwrap_err();
        prop_assert!(matches!(e, Error::Type { .. }), "{:?}", e);
        prop_assert!(e.to_string().starts_with(&format!("{}: ", path.join("."))), "{}", e);
    }
}

/// Accepted but extreme gains make the observer or the torque overflow: the robot is flagged
/// as diverged and frozen at its last finite state (plant, estimates, torques).
#[test]
fn overflowing_gains_freeze_the_robot_at_a_finite_state() {
    for doc in [
        r#"{"observer": {"a_1": 1.5e6}}"#,
        r#"{"observer": {"eta": 1e300}}"#,
        r#"{"observer": {"a_1": 1e300}, "controller": {"kind": "ref2"}}"#,
        r#"{"controller": {"eta_tilde": 1e300}}"#,
        r#"{"controller": {"kind": "pd", "kp": 1e300}}"#,
    ] {
        let cfg = Config::from_json(doc).unwrap();
        let mut b = Batch::new(cfg, 3, 1, Some(1)).unwrap();
        b.step(200);
        for r in b.robots() {
            assert!(r.diverged().is_some(), "{doc}: not flagged");
            let z = r.estimates();
            let (z1, z2, z3) = (z.zhat_1, z.zhat_2, z.zhat_3);
            for x in r
                .state()
                .iter()
                .chain(r.torques())
                .chain(z1)
                .chain(z2)
                .chain(z3)
            {
                assert!(x.is_finite(), "{doc}: non-finite value exported");
            }
            for m in [r.metrics().values(), r.interval_metrics().values()] {
                assert!(
                    m.iter().all(|v| v.is_finite()),
                    "{doc}: non-finite metric {m:?}"
                );
            }
        }
    }
}
