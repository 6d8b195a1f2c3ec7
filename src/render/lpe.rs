//! Light path expressions: regular expressions over the events of a light path, read from the
//! light to the eye, in Heckbert's notation (Heckbert 1990, "Adaptive radiosity textures for
//! bidirectional ray tracing"), as OSL and Arnold write them.
//!
//! Events: `E` the camera; `L` any light, `Lenv` the environment, `Larea` an emissive mesh,
//! `Lpoint` a punctual light; a scattering event is a lobe `D` (diffuse), `G` (glossy: GGX α at
//! least [`crate::bsdf::CAUSTIC_ALPHA`], roughness 0.32 and up) or `S` (specular: sharper),
//! taken in reflection (`RD`, `RG`, `RS`) or in transmission (`TD`, `TG`, `TS`); `D`, `G`, `S`
//! alone match either, `R` and `T` alone any lobe. `.` is any event; `*`, `+`, `?`, `|` and
//! parentheses as usual; spaces are ignored. The full solution is `L.*E`.
//!
//! An expression is compiled once into a deterministic automaton over the ten events
//! ([`Lpe::compile`]); a path traced from the camera carries one state (a byte) per expression
//! and advances it at each event, so evaluating any number of expressions costs a table lookup
//! per event each, whatever the path's length. Paths are traced from the eye, so the automaton
//! is that of the reversed expression, fed the events eye first.

/// One event of a light path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Event {
    /// The camera.
    E,
    /// The environment.
    Lenv,
    /// An emissive mesh.
    Larea,
    /// A punctual light.
    Lpoint,
    /// Diffuse reflection.
    RD,
    /// Glossy reflection.
    RG,
    /// Specular reflection.
    RS,
    /// Diffuse transmission.
    TD,
    /// Glossy transmission.
    TG,
    /// Specular transmission.
    TS,
}

/// Number of events.
pub const EVENTS: usize = 10;

impl Event {
    /// Every event, in the order of their indices.
    pub const ALL: [Event; EVENTS] = [
        Event::E,
        Event::Lenv,
        Event::Larea,
        Event::Lpoint,
        Event::RD,
        Event::RG,
        Event::RS,
        Event::TD,
        Event::TG,
        Event::TS,
    ];

    /// The event's name in expressions.
    pub fn name(self) -> &'static str {
        ["E", "Lenv", "Larea", "Lpoint", "RD", "RG", "RS", "TD", "TG", "TS"][self as usize]
    }
}

/// A set of events, one bit each.
type Set = u16;

const fn set(events: &[Event]) -> Set {
    let mut s = 0;
    let mut i = 0;
    while i < events.len() {
        s |= 1 << events[i] as u16;
        i += 1;
    }
    s
}

const LIGHTS: Set = set(&[Event::Lenv, Event::Larea, Event::Lpoint]);
const REFLECT: Set = set(&[Event::RD, Event::RG, Event::RS]);
const TRANSMIT: Set = set(&[Event::TD, Event::TG, Event::TS]);
const ANY: Set = (1 << EVENTS) - 1;

/// Most automaton states an expression may need, the dead state 0 included: a state is a
/// byte.
pub const MAX_STATES: usize = 256;

/// The longest expression compiled.
pub const MAX_LENGTH: usize = 256;

/// A bad expression: what is wrong and at which character (0-based).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("at character {}: {msg}", .pos + 1)]
pub struct LpeError {
    /// The character's index.
    pub pos: usize,
    /// What is wrong.
    pub msg: String,
}

/// A parsed expression.
#[derive(Clone, Debug)]
enum Node {
    Events(Set),
    Cat(Vec<Node>),
    Alt(Vec<Node>),
    Star(Box<Node>),
    Plus(Box<Node>),
    Opt(Box<Node>),
}

impl Node {
    /// The expression matching the reversed strings.
    fn reversed(self) -> Node {
        match self {
            Node::Cat(v) => Node::Cat(v.into_iter().rev().map(Node::reversed).collect()),
            Node::Alt(v) => Node::Alt(v.into_iter().map(Node::reversed).collect()),
            Node::Star(n) => Node::Star(Box::new(n.reversed())),
            Node::Plus(n) => Node::Plus(Box::new(n.reversed())),
            Node::Opt(n) => Node::Opt(Box::new(n.reversed())),
            e => e,
        }
    }
}

/// Recursive-descent parser: `alt := cat ('|' cat)*`, `cat := post+`,
/// `post := atom ('*' | '+' | '?')*`, `atom := '(' alt ')' | event`.
struct Parser<'a> {
    s: &'a [u8],
    pos: usize,
}

impl Parser<'_> {
    fn err<T>(&self, pos: usize, msg: impl Into<String>) -> Result<T, LpeError> {
        Err(LpeError { pos, msg: msg.into() })
    }

    fn skip_space(&mut self) {
        while self.s.get(self.pos).is_some_and(|c| c.is_ascii_whitespace()) {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_space();
        self.s.get(self.pos).copied()
    }

    fn alt(&mut self) -> Result<Node, LpeError> {
        let mut v = vec![self.cat()?];
        while self.peek() == Some(b'|') {
            self.pos += 1;
            v.push(self.cat()?);
        }
        Ok(if v.len() == 1 { v.remove(0) } else { Node::Alt(v) })
    }

    fn cat(&mut self) -> Result<Node, LpeError> {
        let mut v = Vec::new();
        while let Some(c) = self.peek() {
            if c == b'|' || c == b')' {
                break;
            }
            v.push(self.post()?);
        }
        if v.is_empty() {
            let what = match self.peek() {
                Some(c) => format!("expected an event before '{}'", c as char),
                None => "expected an event".to_string(),
            };
            return self.err(self.pos, what);
        }
        Ok(if v.len() == 1 { v.remove(0) } else { Node::Cat(v) })
    }

    fn post(&mut self) -> Result<Node, LpeError> {
        let mut n = self.atom()?;
        while let Some(c) = self.peek() {
            n = match c {
                b'*' => Node::Star(Box::new(n)),
                b'+' => Node::Plus(Box::new(n)),
                b'?' => Node::Opt(Box::new(n)),
                _ => break,
            };
            self.pos += 1;
        }
        Ok(n)
    }

    fn atom(&mut self) -> Result<Node, LpeError> {
        let at = self.pos;
        let Some(c) = self.peek() else { return self.err(at, "expected an event") };
        let at = self.pos;
        self.pos += 1;
        let rest = &self.s[self.pos..];
        let lobe = |c: Option<&u8>| match c {
            Some(b'D') => Some(0),
            Some(b'G') => Some(1),
            Some(b'S') => Some(2),
            _ => None,
        };
        let events = match c {
            b'(' => {
                let n = self.alt()?;
                if self.peek() != Some(b')') {
                    return self.err(self.pos, format!("'(' at character {} is not closed", at + 1));
                }
                self.pos += 1;
                return Ok(n);
            }
            b')' => return self.err(at, "')' without '('"),
            b'*' | b'+' | b'?' => return self.err(at, format!("'{}' follows nothing", c as char)),
            b'.' => ANY,
            b'E' => set(&[Event::E]),
            b'L' => {
                let (s, n) = if rest.starts_with(b"env") {
                    (set(&[Event::Lenv]), 3)
                } else if rest.starts_with(b"area") {
                    (set(&[Event::Larea]), 4)
                } else if rest.starts_with(b"point") {
                    (set(&[Event::Lpoint]), 5)
                } else {
                    (LIGHTS, 0)
                };
                self.pos += n;
                s
            }
            b'R' | b'T' => {
                let side = if c == b'R' { REFLECT } else { TRANSMIT };
                match lobe(rest.first()) {
                    Some(k) => {
                        self.pos += 1;
                        side & (set(&[Event::RD, Event::TD]) << k)
                    }
                    None => side,
                }
            }
            b'D' | b'G' | b'S' => {
                let k = lobe(Some(&c)).unwrap_or(0);
                set(&[Event::RD, Event::TD]) << k
            }
            _ => {
                return self.err(
                    at,
                    format!(
                        "unknown event '{}' (events: E, L, Lenv, Larea, Lpoint, D, G, S, R, T, RD, RG, RS, TD, TG, TS and .)",
                        c as char
                    ),
                )
            }
        };
        Ok(Node::Events(events))
    }
}

/// A nondeterministic automaton (Thompson's construction): per state, its ε moves and its
/// moves on a set of events.
#[derive(Default)]
struct Nfa {
    eps: Vec<Vec<usize>>,
    moves: Vec<Vec<(Set, usize)>>,
}

impl Nfa {
    fn state(&mut self) -> usize {
        self.eps.push(Vec::new());
        self.moves.push(Vec::new());
        self.eps.len() - 1
    }

    /// Adds `n` between new states; returns (entry, exit).
    fn build(&mut self, n: &Node) -> (usize, usize) {
        match n {
            Node::Events(s) => {
                let (a, b) = (self.state(), self.state());
                self.moves[a].push((*s, b));
                (a, b)
            }
            Node::Cat(v) => {
                let parts: Vec<(usize, usize)> = v.iter().map(|c| self.build(c)).collect();
                for w in parts.windows(2) {
                    self.eps[w[0].1].push(w[1].0);
                }
                (parts[0].0, parts[parts.len() - 1].1)
            }
            Node::Alt(v) => {
                let (a, b) = (self.state(), self.state());
                for c in v {
                    let (x, y) = self.build(c);
                    self.eps[a].push(x);
                    self.eps[y].push(b);
                }
                (a, b)
            }
            Node::Star(c) | Node::Plus(c) | Node::Opt(c) => {
                let (a, b) = (self.state(), self.state());
                let (x, y) = self.build(c);
                self.eps[a].push(x);
                self.eps[y].push(b);
                if !matches!(n, Node::Plus(_)) {
                    self.eps[a].push(b);
                }
                if !matches!(n, Node::Opt(_)) {
                    self.eps[y].push(x);
                }
                (a, b)
            }
        }
    }

    /// The ε-closure of `states`, sorted.
    fn closure(&self, mut states: Vec<usize>) -> Vec<usize> {
        let mut seen = vec![false; self.eps.len()];
        let mut stack = states.clone();
        states.iter().for_each(|&s| seen[s] = true);
        while let Some(s) = stack.pop() {
            for &t in &self.eps[s] {
                if !seen[t] {
                    seen[t] = true;
                    states.push(t);
                    stack.push(t);
                }
            }
        }
        states.sort_unstable();
        states
    }
}

/// A compiled expression: a deterministic automaton over [`Event`]s fed eye first.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lpe {
    /// Per state, the state after each event; state 0 is dead (it never accepts or leaves).
    next: Vec<[u8; EVENTS]>,
    /// Whether each state accepts.
    accept: Vec<bool>,
    /// Per state, the events after which it accepts, one bit each: a path's last event is its
    /// light, so adding a contribution is one lookup ([`Lpe::accepts_after`]).
    accept_after: Vec<u16>,
    /// Per state and event, the lights after which the state that event leads to accepts: a
    /// light sample's contribution is a scattering event then a light
    /// ([`Lpe::accepts_after_two`]).
    accept_two: Vec<[u16; EVENTS]>,
}

impl Lpe {
    /// Compiles `expr`; a bad expression is an error naming the character at fault.
    pub fn compile(expr: &str) -> Result<Lpe, LpeError> {
        if expr.len() > MAX_LENGTH {
            // The automaton's construction takes time in proportion to the length times the
            // states: a hostile key in an accumulation file must not make it long.
            return Err(LpeError {
                pos: MAX_LENGTH,
                msg: format!("the expression is longer than {MAX_LENGTH} characters"),
            });
        }
        let mut p = Parser { s: expr.as_bytes(), pos: 0 };
        let tree = p.alt()?;
        if let Some(c) = p.peek() {
            return p.err(p.pos, format!("unexpected '{}'", c as char));
        }
        let mut nfa = Nfa::default();
        let (entry, exit) = nfa.build(&tree.reversed());
        // Subset construction; state 0 is the empty set (dead).
        let mut sets: Vec<Vec<usize>> = vec![Vec::new(), nfa.closure(vec![entry])];
        let mut next = vec![[0u8; EVENTS]; 2];
        let mut k = 1;
        while k < sets.len() {
            for e in 0..EVENTS {
                let to: Vec<usize> = sets[k]
                    .iter()
                    .flat_map(|&s| nfa.moves[s].iter().filter(|m| m.0 & (1 << e) != 0).map(|m| m.1))
                    .collect();
                let to = nfa.closure(to);
                let index = match sets.iter().position(|s| *s == to) {
                    Some(i) => i,
                    None => {
                        if sets.len() >= MAX_STATES {
                            return Err(LpeError {
                                pos: 0,
                                msg: format!("the expression needs more than {MAX_STATES} automaton states"),
                            });
                        }
                        sets.push(to);
                        next.push([0; EVENTS]);
                        sets.len() - 1
                    }
                };
                next[k][e] = index as u8;
            }
            k += 1;
        }
        let accept: Vec<bool> = sets.iter().map(|s| s.contains(&exit)).collect();
        let accept_after: Vec<u16> = next
            .iter()
            .map(|row| (0..EVENTS).filter(|&e| accept[row[e] as usize]).fold(0u16, |m, e| m | 1 << e))
            .collect();
        let accept_two = next.iter().map(|row| std::array::from_fn(|e| accept_after[row[e] as usize])).collect();
        Ok(Lpe { next, accept, accept_after, accept_two })
    }

    /// The state before any event.
    #[inline]
    pub fn start(&self) -> u8 {
        1
    }

    /// The state after event `e` from state `s`.
    #[inline]
    pub fn step(&self, s: u8, e: Event) -> u8 {
        self.next[s as usize][e as usize]
    }

    /// Whether a path that has reached state `s` matches.
    #[inline]
    pub fn accepts(&self, s: u8) -> bool {
        self.accept[s as usize]
    }

    /// Whether a path in state `s` matches once event `e` (its light) follows:
    /// `accepts(step(s, e))` in one lookup.
    #[inline]
    pub fn accepts_after(&self, s: u8, e: Event) -> bool {
        self.accept_after.get(s as usize).is_some_and(|m| m & (1 << e as u16) != 0)
    }

    /// Whether a path in state `s` matches once event `e` and then light `light` follow:
    /// `accepts(step(step(s, e), light))` in one lookup.
    #[inline]
    pub fn accepts_after_two(&self, s: u8, e: Event, light: Event) -> bool {
        self.accept_two.get(s as usize).is_some_and(|m| m[e as usize] & (1 << light as u16) != 0)
    }

    /// Whether the path of `events`, read from the light to the eye, matches.
    pub fn matches(&self, events: &[Event]) -> bool {
        self.accepts(events.iter().rev().fold(self.start(), |s, &e| self.step(s, e)))
    }

    /// Number of states (the dead one included).
    pub fn states(&self) -> usize {
        self.next.len()
    }
}

/// The built-in light-path passes, with Cycles' names and meaning, and their expressions.
/// Every path `L.*E` matches exactly one of them (but a punctual light seen directly, which
/// no camera ray can hit), so they add up to the beauty.
pub const BUILT_IN: [(&str, &str); 7] = [
    ("emission", "LareaE"),
    ("environment", "LenvE"),
    ("diffuse_direct", "LRDE"),
    ("diffuse_indirect", "L.+RDE"),
    ("glossy_direct", "L(RG|RS)E"),
    ("glossy_indirect", "L.+(RG|RS)E"),
    ("transmission", "L.*TE"),
];

#[cfg(test)]
mod tests {
    use super::Event::*;
    use super::*;

    fn lpe(e: &str) -> Lpe {
        Lpe::compile(e).unwrap_or_else(|err| panic!("{e}: {err}"))
    }

    #[test]
    fn expressions_match_the_paths_they_name() {
        let caustic = lpe("LS+DE");
        assert!(caustic.matches(&[Lenv, RS, RD, E]));
        assert!(caustic.matches(&[Larea, TS, TS, RD, E]));
        assert!(!caustic.matches(&[Lenv, RD, E]));
        assert!(!caustic.matches(&[Lenv, RG, RD, E]));
        assert!(!caustic.matches(&[Lenv, RS, RD, RD, E]));
        let indirect = lpe("L.+DE");
        assert!(indirect.matches(&[Lpoint, RG, RD, E]) && !indirect.matches(&[Lpoint, RD, E]));
        assert!(lpe("L.*E").matches(&[Lenv, E]) && lpe("L.*E").matches(&[Lenv, RD, TG, RS, E]));
        assert!(lpe("Lenv(D|G)?E").matches(&[Lenv, RG, E]) && !lpe("Lenv(D|G)?E").matches(&[Larea, RG, E]));
        assert!(lpe("L T S E").matches(&[Lenv, TS, RS, E]) && !lpe("LTSE").matches(&[Lenv, RS, RS, E]));
        assert!(lpe("LRGE").matches(&[Lenv, RG, E]) && !lpe("LRGE").matches(&[Lenv, TG, E]));
        assert!(lpe("L(D|G)*E").matches(&[Lenv, RD, TG, RG, E]));
    }

    /// The built-in passes partition every path of up to four bounces: each matches exactly
    /// one, but a punctual light seen directly, which matches none.
    #[test]
    fn built_in_passes_partition_the_paths() {
        let passes: Vec<Lpe> = BUILT_IN.iter().map(|(_, e)| lpe(e)).collect();
        let scatter = [RD, RG, RS, TD, TG, TS];
        let mut paths: Vec<Vec<Event>> = vec![vec![]];
        for _ in 0..4 {
            let longer: Vec<Vec<Event>> = paths
                .iter()
                .filter(|p| p.len() == paths.last().map_or(0, |l| l.len()))
                .flat_map(|p| scatter.iter().map(move |&e| [p.clone(), vec![e]].concat()))
                .collect();
            paths.extend(longer);
        }
        let mut n = 0;
        for light in [Lenv, Larea, Lpoint] {
            for middle in &paths {
                let path: Vec<Event> = [vec![light], middle.clone(), vec![E]].concat();
                let hits = passes.iter().filter(|p| p.matches(&path)).count();
                let want = usize::from(!(light == Lpoint && middle.is_empty()));
                assert_eq!(hits, want, "{:?}", path.iter().map(|e| e.name()).collect::<Vec<_>>());
                n += 1;
            }
        }
        assert_eq!(n, 3 * (1 + 6 + 36 + 216 + 1296));
    }

    #[test]
    fn bad_expressions_name_the_character() {
        let cases = [
            ("", 1, "expected an event"),
            ("L(DE", 5, "'(' at character 2 is not closed"),
            ("LD)E", 3, "unexpected ')'"),
            ("*LE", 1, "follows nothing"),
            ("LXE", 2, "unknown event 'X'"),
            ("L|", 3, "expected an event"),
            ("L||E", 3, "expected an event before '|'"),
            ("L()E", 3, "expected an event before ')'"),
        ];
        assert!(Lpe::compile(&"(D|G)".repeat(60)).unwrap_err().msg.contains("longer than 256"));
        for (e, pos, msg) in cases {
            let err = Lpe::compile(e).expect_err(e);
            assert_eq!(err.pos + 1, pos, "{e}: {err}");
            assert!(err.to_string().contains(msg), "{e}: {err}");
        }
    }

    /// The automaton is small and stepping it is a table lookup; a state is a byte however
    /// long the path.
    #[test]
    fn automata_stay_small() {
        for (_, e) in BUILT_IN {
            assert!(lpe(e).states() <= 8, "{e}: {} states", lpe(e).states());
        }
        let long = lpe("L(D|G)(D|G)(D|G)(D|G)(D|G)(D|G)S*E");
        assert!(long.states() < 20);
        assert!(long.matches(&[Lenv, RD, RG, RD, RG, RD, RG, RS, E]));
        for (_, e) in BUILT_IN {
            let l = lpe(e);
            for s in 0..l.states() as u8 {
                for ev in Event::ALL {
                    assert_eq!(l.accepts_after(s, ev), l.accepts(l.step(s, ev)));
                    for light in Event::ALL {
                        assert_eq!(l.accepts_after_two(s, ev, light), l.accepts(l.step(l.step(s, ev), light)));
                    }
                }
            }
        }
    }
}
