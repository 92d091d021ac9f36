//! A compact copy of pest's parse tree, for the AST builder.
//!
//! pest keeps its tree as a queue of start and end tokens (two per pair, some
//! forty bytes each); `Pair::as_rule` reads the end token, and every
//! `into_inner` counts the children by hopping through the queue. On a large
//! file that queue is far bigger than the cache, and the builder spent more
//! time on those scattered reads than pest took to parse. [`Tree::new`] reads
//! the queue once, front to back, into one 16-byte node per pair in preorder,
//! with the index just past its subtree, so that walking the children is a
//! forward scan. Punctuation the builder never reads is left out.

use super::Rule;
use pest::Token;

#[derive(Clone, Copy)]
struct Node {
    rule: Rule,
    start: u32,
    end: u32,
    /// Index of the node after this one's subtree: its next sibling, if any.
    next: u32,
}

pub(super) struct Tree<'i> {
    text: &'i str,
    nodes: Vec<Node>,
}

/// Token rules that carry no information once the tree is built (`:` does:
/// it is the subscript `[:]`).
pub(super) fn dropped(rule: Rule) -> bool {
    matches!(
        rule,
        Rule::SEMI
            | Rule::COMMA
            | Rule::EQ
            | Rule::ASSIGN
            | Rule::LPAREN
            | Rule::RPAREN
            | Rule::LBRACKET
            | Rule::RBRACKET
            | Rule::LBRACE
            | Rule::RBRACE
            | Rule::PLUS
            | Rule::EOI
    )
}

impl<'i> Tree<'i> {
    pub fn new(text: &'i str, pairs: pest::iterators::Pairs<'i, Rule>) -> Tree<'i> {
        // About 0.55 nodes a byte on the generated benchmark file; reserving
        // a little more avoids one copy of the whole vector (untouched pages
        // of a large allocation cost nothing).
        let mut nodes: Vec<Node> = Vec::with_capacity(text.len() / 4 * 3 + 16);
        // Indices of the open nodes; `None` for an open dropped pair.
        let mut open: Vec<Option<usize>> = Vec::with_capacity(64);
        for token in pairs.tokens() {
            match token {
                Token::Start { rule, pos } => {
                    if dropped(rule) {
                        open.push(None);
                    } else {
                        open.push(Some(nodes.len()));
                        let at = pos.pos() as u32;
                        nodes.push(Node {
                            rule,
                            start: at,
                            end: at,
                            next: 0,
                        });
                    }
                }
                Token::End { pos, .. } => {
                    if let Some(Some(i)) = open.pop() {
                        let next = nodes.len() as u32;
                        if let Some(n) = nodes.get_mut(i) {
                            n.end = pos.pos() as u32;
                            n.next = next;
                        }
                    }
                }
            }
        }
        Tree { text, nodes }
    }

    /// The first top-level pair.
    pub fn top(&self) -> Option<Pair<'_>> {
        (!self.nodes.is_empty()).then_some(Pair {
            nodes: &self.nodes,
            text: self.text,
            idx: 0,
        })
    }
}

/// One node of a [`Tree`]: the subset of `pest::iterators::Pair` the builder uses.
#[derive(Clone, Copy)]
pub(super) struct Pair<'t> {
    nodes: &'t [Node],
    text: &'t str,
    idx: usize,
}

impl<'t> Pair<'t> {
    fn node(&self) -> Node {
        self.nodes[self.idx]
    }

    pub fn as_rule(&self) -> Rule {
        self.node().rule
    }

    pub fn start(&self) -> usize {
        self.node().start as usize
    }

    pub fn as_str(&self) -> &'t str {
        let n = self.node();
        self.text
            .get(n.start as usize..n.end as usize)
            .unwrap_or("")
    }

    /// The children, in order.
    pub fn into_inner(self) -> Children<'t> {
        let n = self.node();
        Children {
            nodes: self.nodes,
            text: self.text,
            cur: self.idx + 1,
            end: n.next as usize,
        }
    }
}

pub(super) struct Children<'t> {
    nodes: &'t [Node],
    text: &'t str,
    cur: usize,
    end: usize,
}

impl<'t> Iterator for Children<'t> {
    type Item = Pair<'t>;

    fn next(&mut self) -> Option<Pair<'t>> {
        if self.cur >= self.end {
            return None;
        }
        let p = Pair {
            nodes: self.nodes,
            text: self.text,
            idx: self.cur,
        };
        self.cur = self
            .nodes
            .get(self.cur)
            .map_or(self.end, |n| n.next as usize);
        Some(p)
    }
}
