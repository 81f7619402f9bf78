//! Integration tests of robocook-perception: real RoboCook captures, bad input, no panics on random input.
mod bad_input;
mod frames;
mod real_data;
