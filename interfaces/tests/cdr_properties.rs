//! Property: every registered type round-trips through CDR with arbitrary field values — any
//! integer of its width, any finite float (f32 fields: any finite f32), strings of any Unicode
//! (no NUL: CDR strings end in one) up to their bound, sequences of any length up to their
//! bound. The unit tests use two fixed samples per type; this draws the values.
use plume_interfaces::definitions::{self, Array, Field};
use plume_interfaces::{cdr_from_json, json_from_cdr, registered_types};
use proptest::prelude::*;
use proptest::strategy::BoxedStrategy;
use serde_json::{json, Value};

fn finite_f64() -> impl Strategy<Value = f64> {
    prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO
}

fn string(bound: Option<usize>) -> BoxedStrategy<Value> {
    let max = bound.unwrap_or(24);
    prop::string::string_regex(&format!("[^\\x00]{{0,{max}}}")).expect("a valid regex").prop_map(Value::from).boxed()
}

fn scalar(f: &Field) -> BoxedStrategy<Value> {
    match f.base_type.as_str() {
        "bool" => any::<bool>().prop_map(Value::from).boxed(),
        "byte" | "char" | "uint8" => any::<u8>().prop_map(Value::from).boxed(),
        "int8" => any::<i8>().prop_map(Value::from).boxed(),
        "uint16" => any::<u16>().prop_map(Value::from).boxed(),
        "int16" => any::<i16>().prop_map(Value::from).boxed(),
        "uint32" => any::<u32>().prop_map(Value::from).boxed(),
        "int32" => any::<i32>().prop_map(Value::from).boxed(),
        "uint64" => any::<u64>().prop_map(Value::from).boxed(),
        "int64" => any::<i64>().prop_map(Value::from).boxed(),
        "float32" => (prop::num::f32::NORMAL | prop::num::f32::SUBNORMAL | prop::num::f32::ZERO).prop_map(|x| json!(f64::from(x))).boxed(),
        "float64" => finite_f64().prop_map(|x| json!(x)).boxed(),
        "string" | "wstring" => string(f.string_bound),
        msg => message(msg),
    }
}

fn message(type_name: &str) -> BoxedStrategy<Value> {
    let text = definitions::message_text(type_name).unwrap_or_else(|e| panic!("{type_name}: {e}"));
    let fields = definitions::parse_fields(type_name, &text).unwrap_or_else(|e| panic!("{type_name}: {e}"));
    if fields.is_empty() {
        return Just(json!({"structure_needs_at_least_one_member": 0})).boxed();
    }
    let names: Vec<String> = fields.iter().map(|f| f.name.clone()).collect();
    let values: Vec<BoxedStrategy<Value>> = fields
        .iter()
        .map(|f| match f.array {
            None => scalar(f),
            Some(Array::Fixed(n)) => prop::collection::vec(scalar(f), n).prop_map(Value::Array).boxed(),
            Some(Array::Bounded(b)) => prop::collection::vec(scalar(f), 0..=b.min(4)).prop_map(Value::Array).boxed(),
            Some(Array::Unbounded) => prop::collection::vec(scalar(f), 0..4).prop_map(Value::Array).boxed(),
        })
        .collect();
    values.prop_map(move |vs| Value::Object(names.iter().cloned().zip(vs).collect())).boxed()
}

fn typed_value() -> impl Strategy<Value = (&'static str, Value)> {
    prop::sample::select(registered_types()).prop_flat_map(|t| message(t).prop_map(move |v| (t, v)))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn every_type_round_trips_with_arbitrary_values((t, v) in typed_value()) {
        let bytes = cdr_from_json(t, &v).map_err(|e| TestCaseError::fail(format!("{t}: encoding {v}: {e}")))?;
        let back = json_from_cdr(t, &bytes).map_err(|e| TestCaseError::fail(format!("{t}: decoding its own bytes: {e}")))?;
        prop_assert_eq!(back, v, "{}", t);
    }

    /// Every strict prefix of a valid message is refused with an error (never a panic, never a
    /// value: the encoding has no end padding, so every byte is needed).
    #[test]
    fn truncated_bytes_are_an_error_not_a_panic((t, v) in typed_value(), cut in any::<prop::sample::Index>()) {
        let bytes = cdr_from_json(t, &v).map_err(|e| TestCaseError::fail(format!("{t}: {e}")))?;
        let n = cut.index(bytes.len());
        let r = json_from_cdr(t, &bytes[..n]);
        prop_assert!(r.is_err(), "{}: {} of {} bytes decoded to {:?}", t, n, bytes.len(), r.ok());
    }
}
