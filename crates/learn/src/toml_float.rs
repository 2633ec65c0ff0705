//! Shortest decimal forms for `f32` values in TOML. `toml` writes every float as an `f64`, so an
//! `f32` field holding 0.99 comes out as `0.9900000095367432`; [`shorten_floats`] rewrites each
//! float that is exactly an `f32` as the shortest decimal that reads back to that `f32`.

/// Rewrites, in place, every float of `table` (recursively) that is exactly representable as an
/// `f32` to the `f64` nearest to that `f32`'s shortest decimal form.
pub fn shorten_floats(table: &mut toml::Table) {
    for (_, v) in table.iter_mut() {
        shorten(v);
    }
}

fn shorten(v: &mut toml::Value) {
    match v {
        toml::Value::Float(f) => {
            let single = *f as f32;
            if f.is_finite() && single as f64 == *f {
                if let Ok(d) = single.to_string().parse::<f64>() {
                    *f = d;
                }
            }
        }
        toml::Value::Array(a) => a.iter_mut().for_each(shorten),
        toml::Value::Table(t) => shorten_floats(t),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_values_get_their_shortest_decimal() {
        let mut t = toml::Table::new();
        t.insert("gamma".into(), toml::Value::Float(0.99f32 as f64));
        t.insert("exact".into(), toml::Value::Float(0.1));
        let mut inner = toml::Table::new();
        inner.insert("lr".into(), toml::Value::Float(5e-4f32 as f64));
        t.insert("inner".into(), toml::Value::Table(inner));
        shorten_floats(&mut t);
        let text = toml::to_string(&t).unwrap();
        assert!(text.contains("gamma = 0.99\n"), "{text}");
        assert!(text.contains("exact = 0.1\n"), "{text}");
        assert!(text.contains("lr = 0.0005\n"), "{text}");
    }
}
