//! The keyboard as sticks, without I/O: which key does what, and how a terminal's key presses
//! become held keys.
//!
//! A terminal reports no key releases: a held key arrives as one press, then (after the
//! auto-repeat delay, 250–660 ms depending on the system) as a stream of repeats. [`HeldKeys`]
//! treats a key as held until it has been quiet for a hold window: long after the first press
//! (so the repeat delay does not read as a release), short once repeats arrive (so letting go
//! stops the vehicle quickly).

use std::time::{Duration, Instant};

use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use hitl_schemas::HumanInput;

use crate::shape::{released, Shaping};

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    Forward,
    Back,
    Left,
    Right,
    Climb,
    Descend,
    /// Counter-clockwise: positive yaw.
    YawLeft,
    YawRight,
    /// Toggles the deadman (there is no release to hold it with).
    Deadman,
    StartEpisode,
    EndEpisode,
    Estop,
}

/// A key event as the keyboard model sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyAction {
    /// A press or an auto-repeat (terminals do not tell them apart).
    Press(Key),
    /// Only terminals speaking the kitty keyboard protocol with release reporting enabled send
    /// these; the hold windows make them unnecessary.
    Release(Key),
    /// Ctrl-C: in raw mode it is a key, not a signal. Stop the flow.
    Interrupt,
}

/// The key map (docs/teleop.md): W/S forward/back, A/D left/right, ↑/↓ climb/descend, Q/E yaw
/// left/right, Space deadman, Enter start episode, Backspace end episode, Esc e-stop, Ctrl-C
/// stop. Letters in either case. `None` for every other key.
pub fn action_of(event: &KeyEvent) -> Option<KeyAction> {
    if event.modifiers.contains(KeyModifiers::CONTROL) {
        return matches!(event.code, KeyCode::Char('c' | 'C')).then_some(KeyAction::Interrupt);
    }
    let key = match event.code {
        KeyCode::Char(c) => match c.to_ascii_lowercase() {
            'w' => Key::Forward,
            's' => Key::Back,
            'a' => Key::Left,
            'd' => Key::Right,
            'q' => Key::YawLeft,
            'e' => Key::YawRight,
            ' ' => Key::Deadman,
            _ => return None,
        },
        KeyCode::Up => Key::Climb,
        KeyCode::Down => Key::Descend,
        KeyCode::Enter => Key::StartEpisode,
        KeyCode::Backspace => Key::EndEpisode,
        KeyCode::Esc => Key::Estop,
        _ => return None,
    };
    Some(match event.kind {
        KeyEventKind::Release => KeyAction::Release(key),
        KeyEventKind::Press | KeyEventKind::Repeat => KeyAction::Press(key),
    })
}

/// How long a key counts as held without hearing from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HoldWindows {
    /// After the first press: longer than the auto-repeat delay. X11's default delay is 660 ms,
    /// GNOME's 500 ms, macOS's about 225 ms.
    pub first: Duration,
    /// Once repeats arrive (every 25–50 ms): how quickly a released key reads as released.
    pub repeat: Duration,
}

impl Default for HoldWindows {
    fn default() -> Self {
        HoldWindows {
            first: Duration::from_millis(700),
            repeat: Duration::from_millis(150),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Hold<K> {
    key: K,
    last: Instant,
    repeating: bool,
}

/// Which keys are held, from presses and repeats alone. Time is an input, so this is testable.
#[derive(Debug, Clone)]
pub struct HeldKeys<K> {
    windows: HoldWindows,
    holds: Vec<Hold<K>>,
}

impl<K: Copy + PartialEq> HeldKeys<K> {
    pub fn new(windows: HoldWindows) -> Self {
        HeldKeys {
            windows,
            holds: Vec::new(),
        }
    }

    /// A press or repeat of `key` at `now`. True if it is a fresh press (the key was not held),
    /// false if it continues a hold.
    pub fn press(&mut self, key: K, now: Instant) -> bool {
        let windows = self.windows;
        self.holds.retain(|h| h.is_held(now, windows));
        if let Some(hold) = self.holds.iter_mut().find(|h| h.key == key) {
            hold.last = now;
            hold.repeating = true;
            return false;
        }
        self.holds.push(Hold {
            key,
            last: now,
            repeating: false,
        });
        true
    }

    /// An explicit release (kitty keyboard protocol): not held from now on.
    pub fn release(&mut self, key: K) {
        self.holds.retain(|h| h.key != key);
    }

    pub fn is_held(&self, key: K, now: Instant) -> bool {
        self.holds
            .iter()
            .any(|h| h.key == key && h.is_held(now, self.windows))
    }

    /// Time from `now` until the next held key times out, if any is held: how long a reader may
    /// wait for input before the state changes by itself.
    pub fn next_expiry(&self, now: Instant) -> Option<Duration> {
        self.holds
            .iter()
            .filter(|h| h.is_held(now, self.windows))
            .map(|h| {
                h.window(self.windows)
                    .saturating_sub(now.saturating_duration_since(h.last))
            })
            .min()
    }
}

impl<K> Hold<K> {
    fn window(&self, windows: HoldWindows) -> Duration {
        if self.repeating {
            windows.repeat
        } else {
            windows.first
        }
    }

    fn is_held(&self, now: Instant, windows: HoldWindows) -> bool {
        now.saturating_duration_since(self.last) < self.window(windows)
    }
}

/// The keyboard as a controller: held keys plus the deadman toggle.
#[derive(Debug, Clone)]
pub struct Keyboard {
    held: HeldKeys<Key>,
    deadman: bool,
}

impl Default for Keyboard {
    fn default() -> Self {
        Keyboard::new(HoldWindows::default())
    }
}

impl Keyboard {
    pub fn new(windows: HoldWindows) -> Self {
        Keyboard {
            held: HeldKeys::new(windows),
            deadman: false,
        }
    }

    /// A key event at `now`. Returns the new deadman state when it changed: Space toggles it on
    /// a fresh press (holding Space does not flicker it), Esc releases it.
    pub fn handle(&mut self, action: KeyAction, now: Instant) -> Option<bool> {
        let before = self.deadman;
        match action {
            KeyAction::Press(key) => {
                let fresh = self.held.press(key, now);
                match key {
                    Key::Deadman if fresh => self.deadman = !self.deadman,
                    Key::Estop => self.deadman = false,
                    _ => {}
                }
            }
            KeyAction::Release(key) => self.held.release(key),
            KeyAction::Interrupt => {}
        }
        (self.deadman != before).then_some(self.deadman)
    }

    pub fn deadman(&self) -> bool {
        self.deadman
    }

    /// See [`HeldKeys::next_expiry`].
    pub fn next_expiry(&self, now: Instant) -> Option<Duration> {
        self.held.next_expiry(now)
    }

    /// The keyboard as `HumanInput` at `now`: a held key is a fully deflected stick (times the
    /// gain; the dead zone does not matter at full deflection), opposite keys cancel.
    pub fn input(&self, now: Instant, shaping: &Shaping) -> HumanInput {
        let held = |key| f32::from(u8::from(self.held.is_held(key, now)));
        let axis = |plus, minus| shaping.axis(held(plus) - held(minus), 1.0);
        let mut input = released();
        input.axes = vec![
            axis(Key::Forward, Key::Back),
            axis(Key::Left, Key::Right),
            axis(Key::Climb, Key::Descend),
            axis(Key::YawLeft, Key::YawRight),
        ];
        input.buttons = vec![
            self.held.is_held(Key::StartEpisode, now),
            self.held.is_held(Key::EndEpisode, now),
        ];
        input.deadman = self.deadman;
        input.estop = self.held.is_held(Key::Estop, now);
        input
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    fn key(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    #[test]
    fn a_tap_is_held_for_the_first_window_only() {
        let t0 = Instant::now();
        let mut keys = HeldKeys::new(HoldWindows::default());
        assert!(keys.press('w', t0));
        assert!(keys.is_held('w', t0 + ms(650)), "survives the repeat delay");
        assert!(!keys.is_held('w', t0 + ms(700)));
        assert!(!keys.is_held('s', t0));
    }

    #[test]
    fn a_held_key_stays_held_through_repeats_and_drops_quickly_after() {
        let t0 = Instant::now();
        let mut keys = HeldKeys::new(HoldWindows::default());
        keys.press('w', t0);
        // X11: first repeat after 660 ms, then every 40 ms.
        let mut t = t0 + ms(660);
        assert!(!keys.press('w', t), "a repeat is not a fresh press");
        for _ in 0..50 {
            for step in [10, 20, 30, 39] {
                assert!(keys.is_held('w', t + ms(step)));
            }
            t += ms(40);
            keys.press('w', t);
        }
        // Released after the last repeat at `t`: gone within the repeat window.
        assert!(keys.is_held('w', t + ms(149)));
        assert!(!keys.is_held('w', t + ms(150)));
        assert_eq!(keys.next_expiry(t + ms(150)), None);
    }

    #[test]
    fn a_press_after_the_key_timed_out_is_fresh_again() {
        let t0 = Instant::now();
        let mut keys = HeldKeys::new(HoldWindows::default());
        keys.press('w', t0);
        keys.press('w', t0 + ms(500));
        assert!(keys.press('w', t0 + ms(900)), "quiet for 400 ms > 150 ms");
        assert!(
            keys.is_held('w', t0 + ms(1500)),
            "and gets the first window"
        );
    }

    #[test]
    fn release_is_immediate() {
        let t0 = Instant::now();
        let mut keys = HeldKeys::new(HoldWindows::default());
        keys.press('w', t0);
        keys.release('w');
        assert!(!keys.is_held('w', t0));
    }

    #[test]
    fn next_expiry_is_the_soonest_timeout() {
        let t0 = Instant::now();
        let mut keys = HeldKeys::new(HoldWindows::default());
        assert_eq!(keys.next_expiry(t0), None);
        keys.press('a', t0);
        keys.press('b', t0 + ms(100));
        keys.press('b', t0 + ms(200));
        assert_eq!(keys.next_expiry(t0 + ms(200)), Some(ms(150)));
        assert_eq!(keys.next_expiry(t0 + ms(400)), Some(ms(300)));
    }

    #[test]
    fn the_key_map() {
        let press = |code| action_of(&key(code));
        assert_eq!(
            press(KeyCode::Char('w')),
            Some(KeyAction::Press(Key::Forward))
        );
        assert_eq!(
            press(KeyCode::Char('W')),
            Some(KeyAction::Press(Key::Forward))
        );
        assert_eq!(
            press(KeyCode::Char('q')),
            Some(KeyAction::Press(Key::YawLeft))
        );
        assert_eq!(press(KeyCode::Up), Some(KeyAction::Press(Key::Climb)));
        assert_eq!(
            press(KeyCode::Char(' ')),
            Some(KeyAction::Press(Key::Deadman))
        );
        assert_eq!(
            press(KeyCode::Enter),
            Some(KeyAction::Press(Key::StartEpisode))
        );
        assert_eq!(
            press(KeyCode::Backspace),
            Some(KeyAction::Press(Key::EndEpisode))
        );
        assert_eq!(press(KeyCode::Esc), Some(KeyAction::Press(Key::Estop)));
        assert_eq!(press(KeyCode::Char('x')), None);
        assert_eq!(press(KeyCode::Left), None);
        let ctrl_c = KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert_eq!(action_of(&ctrl_c), Some(KeyAction::Interrupt));
        let ctrl_w = KeyEvent::new(KeyCode::Char('w'), KeyModifiers::CONTROL);
        assert_eq!(action_of(&ctrl_w), None, "not a stick");
        let release = KeyEvent::new_with_kind(
            KeyCode::Char('d'),
            KeyModifiers::NONE,
            KeyEventKind::Release,
        );
        assert_eq!(action_of(&release), Some(KeyAction::Release(Key::Right)));
    }

    #[test]
    fn keys_are_full_sticks_times_the_gain() {
        let t0 = Instant::now();
        let shaping = Shaping {
            dead_zone: 0.1,
            gain: 0.5,
        };
        let mut keyboard = Keyboard::default();
        for k in [Key::Forward, Key::Right, Key::Climb, Key::YawLeft] {
            keyboard.handle(KeyAction::Press(k), t0);
        }
        let input = keyboard.input(t0, &shaping);
        assert_eq!(input.axes, vec![0.5, -0.5, 0.5, 0.5]);
        keyboard.handle(KeyAction::Press(Key::Back), t0);
        assert_eq!(keyboard.input(t0, &shaping).axis(HumanInput::FORWARD), 0.0);
        assert_eq!(keyboard.input(t0 + ms(800), &shaping), released());
    }

    #[test]
    fn space_toggles_the_deadman_once_per_press() {
        let t0 = Instant::now();
        let mut keyboard = Keyboard::default();
        assert_eq!(
            keyboard.handle(KeyAction::Press(Key::Deadman), t0),
            Some(true)
        );
        // Holding Space: repeats do not toggle it back.
        for step in [500, 540, 580] {
            assert_eq!(
                keyboard.handle(KeyAction::Press(Key::Deadman), t0 + ms(step)),
                None
            );
        }
        assert!(keyboard.input(t0 + ms(600), &Shaping::default()).deadman);
        // A second press, after letting go.
        assert_eq!(
            keyboard.handle(KeyAction::Press(Key::Deadman), t0 + ms(1000)),
            Some(false)
        );
        assert!(!keyboard.input(t0 + ms(1000), &Shaping::default()).deadman);
    }

    #[test]
    fn escape_is_an_estop_and_drops_the_deadman() {
        let t0 = Instant::now();
        let mut keyboard = Keyboard::default();
        keyboard.handle(KeyAction::Press(Key::Deadman), t0);
        assert_eq!(
            keyboard.handle(KeyAction::Press(Key::Estop), t0 + ms(10)),
            Some(false)
        );
        let input = keyboard.input(t0 + ms(20), &Shaping::default());
        assert!(input.estop && !input.deadman);
        assert!(!keyboard.input(t0 + ms(800), &Shaping::default()).estop);
    }

    #[test]
    fn episode_keys_are_buttons_in_humaninput_order() {
        let t0 = Instant::now();
        let mut keyboard = Keyboard::default();
        keyboard.handle(KeyAction::Press(Key::EndEpisode), t0);
        let input = keyboard.input(t0, &Shaping::default());
        assert!(input.button(HumanInput::END_EPISODE));
        assert!(!input.button(HumanInput::START_EPISODE));
    }

    const KEYS: [Key; 12] = [
        Key::Forward,
        Key::Back,
        Key::Left,
        Key::Right,
        Key::Climb,
        Key::Descend,
        Key::YawLeft,
        Key::YawRight,
        Key::Deadman,
        Key::StartEpisode,
        Key::EndEpisode,
        Key::Estop,
    ];

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(10_000))]

        /// Any presses, repeats and releases, at times that stall, jump or run backwards (as
        /// events read out of order would): no panic, axes finite in -1..1, both buttons, and
        /// no state lasting longer than the first hold window without a key.
        #[test]
        fn any_keys_at_any_times_give_a_sane_input(
            events in proptest::collection::vec((0u8..3, 0usize..12, -2_000i64..2_000), 1..100),
            gain in proptest::prelude::any::<f32>(),
        ) {
            let t0 = Instant::now() + ms(10_000);
            let shaping = Shaping { dead_zone: 0.1, gain };
            let mut keyboard = Keyboard::default();
            let (mut t, mut latest) = (t0, t0);
            for (kind, key, step_ms) in events {
                let step = ms(step_ms.unsigned_abs());
                t = if step_ms >= 0 { t + step } else { t.checked_sub(step).unwrap_or(t) };
                latest = latest.max(t);
                let key = KEYS[key];
                let action = match kind {
                    0 => KeyAction::Press(key),
                    1 => KeyAction::Release(key),
                    _ => KeyAction::Interrupt,
                };
                keyboard.handle(action, t);
                let input = keyboard.input(t, &shaping);
                proptest::prop_assert_eq!(input.axes.len(), 4);
                proptest::prop_assert_eq!(input.buttons.len(), 2);
                for a in &input.axes {
                    proptest::prop_assert!(a.is_finite() && (-1.0..=1.0).contains(a), "{}", a);
                }
                if let Some(expiry) = keyboard.next_expiry(t) {
                    proptest::prop_assert!(expiry <= HoldWindows::default().first);
                }
            }
            let later = latest + HoldWindows::default().first;
            let input = keyboard.input(later, &shaping);
            proptest::prop_assert_eq!(input.axes, vec![0.0; 4], "every key times out");
        }
    }
}
