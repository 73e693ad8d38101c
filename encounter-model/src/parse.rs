//! The parameter files' text format: sections headed `# name`, numbers
//! separated by spaces (see data/encounter-models/README.md).

use crate::{DYNAMIC, EncounterModel, Network, Variable};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ModelError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// `line` is 1-based; 0 where the problem is the file as a whole.
    #[error("{path}:{line}: `{section}`: {message}")]
    Parse { path: String, line: usize, section: String, message: String },
}

struct Section<'a> {
    name: &'a str,
    /// (1-based line number, text) of each non-empty line.
    lines: Vec<(usize, &'a str)>,
    header_line: usize,
}

struct Reader<'a> {
    origin: &'a str,
    sections: Vec<Section<'a>>,
}

impl<'a> Reader<'a> {
    fn new(text: &'a str, origin: &'a str) -> Self {
        let mut sections: Vec<Section<'a>> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if let Some(name) = line.strip_prefix('#') {
                sections.push(Section { name: name.trim(), lines: Vec::new(), header_line: i + 1 });
            } else if !line.trim().is_empty()
                && let Some(s) = sections.last_mut()
            {
                s.lines.push((i + 1, line));
            }
        }
        Self { origin, sections }
    }

    fn error(&self, line: usize, section: &str, message: impl Into<String>) -> ModelError {
        ModelError::Parse { path: self.origin.into(), line, section: section.into(), message: message.into() }
    }

    fn section(&self, name: &str) -> Result<&Section<'a>, ModelError> {
        self.sections.iter().find(|s| s.name == name).ok_or_else(|| self.error(0, name, "section missing"))
    }

    /// Every number of a section, with the line each came from.
    fn numbers(&self, name: &str) -> Result<Vec<(usize, f64)>, ModelError> {
        let s = self.section(name)?;
        let mut out = Vec::new();
        for &(line, text) in &s.lines {
            for word in text.split_whitespace() {
                let v: f64 = word.parse().map_err(|_| self.error(line, name, format!("'{word}' is not a number")))?;
                if !v.is_finite() || v < 0.0 && name.starts_with("N_") {
                    return Err(self.error(line, name, format!("'{word}' is not a count")));
                }
                out.push((line, v));
            }
        }
        Ok(out)
    }

    fn labels(&self, name: &str) -> Result<Vec<String>, ModelError> {
        let s = self.section(name)?;
        let text: Vec<&str> = s.lines.iter().map(|l| l.1).collect();
        let labels: Vec<String> = text
            .join(" ")
            .split(',')
            .map(|l| l.trim().trim_matches('"').to_owned())
            .filter(|l| !l.is_empty())
            .collect();
        if labels.is_empty() {
            return Err(self.error(s.header_line, name, "no labels"));
        }
        Ok(labels)
    }

    fn sizes(&self, name: &str, n: usize) -> Result<Vec<usize>, ModelError> {
        let nums = self.numbers(name)?;
        let line = nums.first().map_or(self.section(name)?.header_line, |x| x.0);
        if nums.len() != n {
            return Err(self.error(line, name, format!("{} values for {n} variables", nums.len())));
        }
        nums.iter()
            .map(|&(l, v)| {
                if v >= 1.0 && v.fract() == 0.0 && v <= 1000.0 {
                    Ok(v as usize)
                } else {
                    Err(self.error(l, name, format!("{v} is not a number of bins")))
                }
            })
            .collect()
    }

    /// The adjacency matrix (row = parent, column = child) as parent lists.
    fn graph(&self, name: &str, n: usize) -> Result<Vec<Vec<usize>>, ModelError> {
        let s = self.section(name)?;
        if s.lines.len() != n {
            return Err(self.error(s.header_line, name, format!("{} rows for {n} variables", s.lines.len())));
        }
        let mut parents = vec![Vec::new(); n];
        for (row, &(line, text)) in s.lines.iter().enumerate() {
            let cells: Vec<&str> = text.split_whitespace().collect();
            if cells.len() != n {
                return Err(self.error(line, name, format!("{} columns for {n} variables", cells.len())));
            }
            for (col, cell) in cells.iter().enumerate() {
                match *cell {
                    "0" => {}
                    "1" if row != col => parents[col].push(row),
                    _ => return Err(self.error(line, name, format!("'{cell}' at column {} is not an edge", col + 1))),
                }
            }
        }
        if !acyclic(&parents) {
            return Err(self.error(s.header_line, name, "the graph has a cycle"));
        }
        Ok(parents)
    }

    /// A network; `has_table(var)` says which variables the counts cover.
    fn network(&self, suffix: &str, has_table: impl Fn(&[Vec<usize>], usize) -> bool) -> Result<Network, ModelError> {
        let labels = self.labels(&format!("labels_{suffix}"))?;
        let n = labels.len();
        let parents = self.graph(&format!("G_{suffix}"), n)?;
        let bins = self.sizes(&format!("r_{suffix}"), n)?;
        let name = format!("N_{suffix}");
        let counts = self.numbers(&name)?;
        let mut at = 0;
        let mut tables = Vec::with_capacity(n);
        for var in 0..n {
            if !has_table(&parents, var) {
                tables.push(None);
                continue;
            }
            let size = bins[var] * parents[var].iter().map(|&p| bins[p]).product::<usize>();
            let Some(slice) = counts.get(at..at + size) else {
                let line = counts.last().map_or(0, |c| c.0);
                return Err(self.error(
                    line,
                    &name,
                    format!(
                        "{} counts, but the graph and bins need more (variable '{}' starts at {at})",
                        counts.len(),
                        labels[var]
                    ),
                ));
            };
            tables.push(Some(slice.iter().map(|c| c.1).collect()));
            at += size;
        }
        if at != counts.len() {
            let line = counts.get(at).map_or(0, |c| c.0);
            return Err(self.error(line, &name, format!("{} counts, the graph and bins need {at}", counts.len())));
        }
        Ok(Network { labels, parents, bins, counts: tables })
    }
}

fn acyclic(parents: &[Vec<usize>]) -> bool {
    let n = parents.len();
    let mut done = vec![false; n];
    for _ in 0..n {
        for v in 0..n {
            if !done[v] && parents[v].iter().all(|&p| done[p]) {
                done[v] = true;
            }
        }
    }
    done.iter().all(|&d| d)
}

pub(crate) fn parse(text: &str, origin: &str) -> Result<EncounterModel, ModelError> {
    let r = Reader::new(text, origin);
    // Every initial variable has a table; in the transition network only the
    // variables at t + 1 (those with parents) do.
    let initial = r.network("initial", |_, _| true)?;
    let transition = r.network("transition", |parents, var| !parents[var].is_empty())?;
    let mut index = [None; 7];
    for v in Variable::ALL {
        index[v as usize] = initial.labels.iter().position(|l| l == v.label());
        if index[v as usize].is_none() && !matches!(v, Variable::Geography | Variable::Airspace) {
            return Err(r.error(0, "labels_initial", format!("no variable '{}'", v.label())));
        }
    }
    let boundaries = boundaries(&r, initial.labels.len())?;
    for (var, edges) in boundaries.iter().enumerate() {
        if let Some(e) = edges
            && e.len() != initial.bins[var] + 1
        {
            let line = r.section("boundaries")?.lines[var].0;
            return Err(r.error(line, "boundaries", format!("{} edges for {} bins", e.len(), initial.bins[var])));
        }
    }
    let rates: Vec<f64> = r.numbers("resample_rates")?.into_iter().map(|x| x.1).collect();
    if rates.len() != initial.labels.len() || rates.iter().any(|p| !(0.0..=1.0).contains(p)) {
        let line = r.section("resample_rates")?.header_line + 1;
        return Err(r.error(line, "resample_rates", "one probability (0…1) per initial variable"));
    }
    let mut temporal = [(0, 0); 3];
    for (k, var) in DYNAMIC.iter().enumerate() {
        let base = var.label();
        let find = |suffix: &str| transition.labels.iter().position(|l| *l == format!("{base}{suffix}"));
        match (find("(t)"), find("(t+1)")) {
            (Some(now), Some(next)) => temporal[k] = (now, next),
            _ => return Err(r.error(0, "labels_transition", format!("no '{base}(t)' and '{base}(t+1)'"))),
        }
    }
    // The transition network's other variables are the initial ones, by name and bins.
    for (i, label) in initial.labels.iter().enumerate() {
        let t = transition.labels.iter().position(|l| l == label || *l == format!("{label}(t)"));
        if t.map(|t| transition.bins[t]) != Some(initial.bins[i]) {
            return Err(r.error(
                0,
                "r_transition",
                format!("'{label}' is not in the transition network with its bins"),
            ));
        }
    }
    Ok(EncounterModel { initial, transition, boundaries, resample_rates: rates, temporal, index })
}

fn boundaries(r: &Reader, n: usize) -> Result<Vec<Option<Vec<f64>>>, ModelError> {
    let s = r.section("boundaries")?;
    if s.lines.len() != n {
        return Err(r.error(s.header_line, "boundaries", format!("{} rows for {n} variables", s.lines.len())));
    }
    s.lines
        .iter()
        .map(|&(line, text)| {
            if text.trim() == "*" {
                return Ok(None);
            }
            let edges: Vec<f64> = text
                .split_whitespace()
                .map(|w| w.parse().map_err(|_| r.error(line, "boundaries", format!("'{w}' is not a number"))))
                .collect::<Result<_, _>>()?;
            if edges.iter().any(|e| !e.is_finite()) || edges.windows(2).any(|w| w[0] >= w[1]) {
                return Err(r.error(line, "boundaries", "edges must increase"));
            }
            Ok(Some(edges))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-state toy model in the files' format: L, v, and the three dynamic
    /// variables, each with two bins; the transition network's t + 1 variables
    /// depend on their own value at t.
    fn toy() -> String {
        let dyn_edges = "0 0 0 0 0 1 0 0\n0 0 0 0 0 0 1 0\n0 0 0 0 0 0 0 1\n";
        format!(
            "# labels_initial\n\"L\", \"v\", \"\\dot v\", \"\\dot h\", \"\\dot \\psi\"\n\
             # G_initial\n0 1 0 0 0\n0 0 0 0 0\n0 0 0 0 0\n0 0 0 0 0\n0 0 0 0 0\n\
             # r_initial\n2 2 2 2 2\n\
             # N_initial\n5 5 1 2 3 4 1 1 1 1 1 1\n\
             # labels_transition\n\"L\", \"v\", \"\\dot v(t)\", \"\\dot h(t)\", \"\\dot \\psi(t)\", \"\\dot v(t+1)\", \"\\dot h(t+1)\", \"\\dot \\psi(t+1)\"\n\
             # G_transition\n0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0\n{dyn_edges}0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0\n\
             # r_transition\n2 2 2 2 2 2 2 2\n\
             # N_transition\n9 1 1 9 9 1 1 9 9 1 1 9\n\
             # boundaries\n0 500 1000\n0 50 100\n-1 0 1\n-500 0 500\n-3 0 3\n\
             # resample_rates\n0 0 0.1 0.1 0.1\n"
        )
    }

    fn error_of(text: &str) -> (usize, String, String) {
        match parse(text, "toy.txt") {
            Err(ModelError::Parse { line, section, message, .. }) => (line, section, message),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn the_toy_model_reads() {
        let m = parse(&toy(), "toy.txt").unwrap();
        assert_eq!(m.initial.parents[1], vec![0]);
        assert_eq!(m.initial.counts_for(1, 1), &[3.0, 4.0]);
        assert_eq!(m.temporal, [(2, 5), (3, 6), (4, 7)]);
        assert_eq!(m.var(Variable::Geography), None);
    }

    #[test]
    fn a_bad_count_names_its_line_and_section() {
        let text = toy().replace("5 5 1 2 3 4", "5 5 1 x 3 4");
        let (line, section, message) = error_of(&text);
        assert_eq!((line, section.as_str()), (12, "N_initial"));
        assert!(message.contains("'x'"), "{message}");
        let text = toy().replace("5 5 1 2 3 4", "5 5 1 -2 3 4");
        assert!(error_of(&text).2.contains("not a count"));
    }

    #[test]
    fn too_few_or_too_many_counts_are_refused() {
        let text = toy().replace("5 5 1 2 3 4 1 1 1 1 1 1", "5 5 1 2 3 4 1 1 1 1 1");
        assert!(error_of(&text).2.contains("need more"), "{:?}", error_of(&text));
        let text = toy().replace("5 5 1 2 3 4 1 1 1 1 1 1", "5 5 1 2 3 4 1 1 1 1 1 1 7");
        assert!(error_of(&text).2.contains("need 12"), "{:?}", error_of(&text));
    }

    #[test]
    fn structural_errors_are_refused() {
        assert_eq!(error_of(&toy().replace("# resample_rates", "# rates")).1, "resample_rates");
        let cyclic = toy().replace("0 1 0 0 0\n0 0 0 0 0\n", "0 1 0 0 0\n1 0 0 0 0\n");
        assert!(error_of(&cyclic).2.contains("cycle"));
        let edges = toy().replace("0 500 1000\n", "0 1000 500\n");
        assert_eq!(error_of(&edges).1, "boundaries");
        let bins = toy().replace("# r_initial\n2 2 2 2 2", "# r_initial\n2 2 2 2");
        assert!(error_of(&bins).2.contains("4 values for 5 variables"));
    }
}
