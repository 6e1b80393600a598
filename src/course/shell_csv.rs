//! Shell Eco-marathon's track CSV: `Distance from Lap Line (m), Elevation (m), UTMX,
//! UTMY, LongX, LatY`. Only `LongX`/`LatY` are used: the `UTMX`/`UTMY` columns of the
//! files handed to teams are not always UTM (Silesia Ring's are the Polish grid, EPSG:2180).

use super::{CourseError, TraceLine};

pub fn read(text: &str) -> Result<Vec<TraceLine>, CourseError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| CourseError::Parse(format!("not a CSV file: {e}")))?
        .clone();
    let col = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
    let (Some(lon_i), Some(lat_i)) = (col("LongX"), col("LatY")) else {
        return Err(CourseError::Parse(format!(
            "a Shell track CSV needs LongX and LatY columns; the header is `{}`",
            headers.iter().collect::<Vec<_>>().join(",")
        )));
    };
    let mut points = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| CourseError::Parse(format!("line {line}: {e}")))?;
        let num = |j: usize, what: &str| {
            rec.get(j)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| {
                    CourseError::Parse(format!(
                        "line {line}: {what} `{}` is not a number",
                        rec.get(j).unwrap_or("")
                    ))
                })
        };
        points.push((num(lon_i, "LongX")?, num(lat_i, "LatY")?));
    }
    Ok(vec![TraceLine {
        name: None,
        aliases: Vec::new(),
        points,
    }])
}
