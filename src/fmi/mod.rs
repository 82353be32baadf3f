//! FMI layer (to come)
