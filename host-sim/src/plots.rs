//! The seed's figures as PNG (being written).
