//! λ-returns over imagined trajectories, and LVM's min-of-critics target.

use tch::Tensor;

/// TD(λ) returns, computed backwards as in Dreamer v1:
/// `R_t = r_t + d_t · ((1 − λ) V_{t+1} + λ R_{t+1})`, with `R_H = V_H = bootstrap`.
///
/// `reward`, `value` (V_t of the state *after* step t, i.e. V_{t+1} in the formula above is
/// `value[t]`), `discount`: [H, N]; `bootstrap`: [N] (the value at the horizon) -> [H, N].
/// Equal to the paper's `(1−λ) Σ_{n=1}^{H−1} λ^{n−1} V_N^n + λ^{H−1} V_N^H` when the discounts
/// are γ.
pub fn lambda_return(
    reward: &Tensor,
    next_value: &Tensor,
    discount: &Tensor,
    bootstrap: &Tensor,
    lambda: f64,
) -> Tensor {
    let horizon = reward.size()[0];
    let mut next = bootstrap.shallow_clone();
    let mut out = Vec::with_capacity(horizon as usize);
    for t in (0..horizon).rev() {
        let (r, v, d) = (reward.get(t), next_value.get(t), discount.get(t));
        next = r + d * (v * (1.0 - lambda) + &next * lambda);
        out.push(next.shallow_clone());
    }
    out.reverse();
    Tensor::stack(&out, 0)
}

/// LVM's critic target (clipped double-Q style): the element-wise minimum of the λ-returns
/// computed with each critic's values. [H, N] × n -> [H, N]; one return is passed through.
pub fn min_target(returns: &[Tensor]) -> Tensor {
    let mut it = returns.iter();
    let first = it.next().expect("at least one critic").shallow_clone();
    it.fold(first, |acc, r| acc.minimum(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn col(v: &[f32]) -> Tensor {
        Tensor::from_slice(v).view([-1, 1])
    }

    #[test]
    fn lambda_return_matches_a_hand_worked_three_step_example() {
        // r = (1, 2, 3), V(s_1..s_3) = (10, 20, 30), bootstrap V(s_3) = 30, γ = 0.9, λ = 0.5.
        // R_2 = 3 + 0.9 (0.5·30 + 0.5·30)            = 30
        // R_1 = 2 + 0.9 (0.5·20 + 0.5·30)            = 24.5
        // R_0 = 1 + 0.9 (0.5·10 + 0.5·24.5)          = 16.525
        let r = lambda_return(
            &col(&[1., 2., 3.]),
            &col(&[10., 20., 30.]),
            &col(&[0.9, 0.9, 0.9]),
            &Tensor::from_slice(&[30f32]),
            0.5,
        );
        let got: Vec<f32> = r.view([-1]).try_into().unwrap();
        let want = [16.525f32, 24.5, 30.0];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-4, "{got:?} vs {want:?}");
        }
        // λ = 1: discounted Monte-Carlo return plus bootstrap: 1 + .9·2 + .81·3 + .729·30.
        let mc = lambda_return(
            &col(&[1., 2., 3.]),
            &col(&[10., 20., 30.]),
            &col(&[0.9, 0.9, 0.9]),
            &Tensor::from_slice(&[30f32]),
            1.0,
        );
        assert!((mc.double_value(&[0, 0]) - (1.0 + 1.8 + 2.43 + 21.87)).abs() < 1e-4);
        // λ = 0: one-step TD targets r_t + γ V_{t+1}.
        let td = lambda_return(
            &col(&[1., 2., 3.]),
            &col(&[10., 20., 30.]),
            &col(&[0.9, 0.9, 0.9]),
            &Tensor::from_slice(&[30f32]),
            0.0,
        );
        assert!((td.double_value(&[1, 0]) - (2.0 + 0.9 * 20.0)).abs() < 1e-4);
        // A terminal discount of 0 cuts the bootstrap: R_2 = r_2.
        let cut = lambda_return(
            &col(&[1., 2., 3.]),
            &col(&[10., 20., 30.]),
            &col(&[0.9, 0.9, 0.0]),
            &Tensor::from_slice(&[30f32]),
            0.5,
        );
        assert!((cut.double_value(&[2, 0]) - 3.0).abs() < 1e-6);
    }

    #[test]
    fn min_target_takes_the_elementwise_minimum_of_two_critics() {
        // Critic 1 is pessimistic on the first state, critic 2 on the second.
        let a = Tensor::from_slice(&[1.0f32, 5.0, -2.0]);
        let b = Tensor::from_slice(&[3.0f32, 4.0, -2.5]);
        let got: Vec<f32> = min_target(&[a.shallow_clone(), b]).try_into().unwrap();
        assert_eq!(got, vec![1.0, 4.0, -2.5]);
        let single: Vec<f32> = min_target(&[a]).try_into().unwrap();
        assert_eq!(single, vec![1.0, 5.0, -2.0]);
    }
}
