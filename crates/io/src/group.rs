//! Grouping the rows of a [`Table`] by key columns, with polars' group-by.
//!
//! The experiments' aggregate tables are "one row per (setting, learner, metric)": the grouping
//! is polars' (`DataFrame::group_by_stable`, groups in order of first appearance), the statistics
//! of each group (bootstrap intervals) are computed by the caller from the row indices.

use polars::prelude::{Column as PlColumn, DataFrame, GroupsIndicator};

use crate::error::{IoError, Result};
use crate::table::{Column, Table};

impl Table {
    /// The row indices of each group of equal values in the `keys` columns, groups in order of
    /// their first row, rows in table order within a group.
    ///
    /// # Errors
    /// [`IoError::MissingColumn`] naming a key column the table lacks; [`IoError::Format`] if
    /// polars cannot group (never for a well-formed table).
    pub fn group_rows(&self, keys: &[&str]) -> Result<Vec<Vec<usize>>> {
        let mut cols = Vec::with_capacity(keys.len());
        for k in keys {
            let c = self.column(k).ok_or_else(|| IoError::MissingColumn {
                path: "<table>".into(),
                column: (*k).to_string(),
                found: self.names().join(", "),
            })?;
            cols.push(match c {
                Column::F64(v) => PlColumn::new((*k).into(), v),
                Column::I64(v) => PlColumn::new((*k).into(), v),
                Column::Str(v) => PlColumn::new((*k).into(), v),
            });
        }
        if keys.is_empty() {
            return Ok(vec![(0..self.n_rows()).collect()]);
        }
        let format = |e: polars::prelude::PolarsError| IoError::Format {
            path: "<table>".into(),
            action: "grouping rows".into(),
            message: e.to_string(),
        };
        let df = DataFrame::new(self.n_rows(), cols).map_err(format)?;
        let gb = df.group_by_stable(keys.iter().copied()).map_err(format)?;
        Ok(gb
            .get_groups()
            .iter()
            .map(|g| match g {
                GroupsIndicator::Idx((_, idx)) => idx.iter().map(|&i| i as usize).collect(),
                GroupsIndicator::Slice([first, len]) => {
                    (first as usize..(first + len) as usize).collect()
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_in_order_of_first_appearance() {
        let t = Table::new()
            .with_column("learner", vec!["fast", "slow", "fast", "slow", "fast"])
            .unwrap()
            .with_column("n0", vec![30i64, 30, 300, 30, 30])
            .unwrap()
            .with_column("x", vec![1.0, 2.0, 3.0, 4.0, 5.0])
            .unwrap();
        assert_eq!(
            t.group_rows(&["learner", "n0"]).unwrap(),
            vec![vec![0, 4], vec![1, 3], vec![2]]
        );
        assert_eq!(
            t.group_rows(&["learner"]).unwrap(),
            vec![vec![0, 2, 4], vec![1, 3]]
        );
        assert_eq!(t.group_rows(&[]).unwrap(), vec![vec![0, 1, 2, 3, 4]]);
        let e = t.group_rows(&["nope"]).unwrap_err().to_string();
        assert!(e.contains("nope"), "{e}");
    }
}
