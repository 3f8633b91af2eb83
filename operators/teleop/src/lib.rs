//! `teleop`: a gamepad or the keyboard as `HumanInput`. Work in progress.
